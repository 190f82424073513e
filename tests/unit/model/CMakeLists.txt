idmat_unit_test(test_model_name SOURCES test_name.c LIBS idmat_model)
idmat_unit_test(test_model_entity SOURCES test_entity.c LIBS idmat_model)
idmat_unit_test(test_model_index SOURCES test_index.c LIBS idmat_model)
idmat_unit_test(test_model_patch SOURCES test_patch.c LIBS idmat_model)
# Every allocation made to fail in turn: malloc and friends wrapped at link time.
idmat_unit_test(test_model_oom SOURCES test_oom.c
  LIBS idmat_model "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc" LABELS fault)
idmat_unit_test(test_model_json SOURCES test_json.c LIBS idmat_model m)
idmat_unit_test(test_model_openconfig SOURCES test_openconfig.c LIBS idmat_model m)
target_compile_definitions(test_model_openconfig PRIVATE
  IDMAT_OC_FIXTURES="${PROJECT_SOURCE_DIR}/tests/data/openconfig")
