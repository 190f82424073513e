idmat_unit_test(test_config SOURCES test_config.c LIBS idmat_server)
