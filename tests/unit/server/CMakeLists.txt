idmat_unit_test(test_config SOURCES test_config.c LIBS idmat_server)
idmat_unit_test(test_args SOURCES test_args.c LIBS idmat_server)
# Table rows name only the fields they need.
target_compile_options(test_args PRIVATE -Wno-missing-field-initializers)
idmat_unit_test(test_gc_lease SOURCES test_gc_lease.c LIBS idmat_server)
