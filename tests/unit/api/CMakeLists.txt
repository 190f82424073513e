idmat_unit_test(test_routes SOURCES test_routes.c LIBS idmat_api)
set_property(TEST test_routes APPEND PROPERTY ENVIRONMENT
  "IDMAT_OPENAPI=${PROJECT_SOURCE_DIR}/openapi/openapi.yaml")
