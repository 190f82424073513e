idmat_unit_test(test_model_name SOURCES test_name.c LIBS idmat_model)
