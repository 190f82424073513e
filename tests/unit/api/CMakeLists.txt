idmat_unit_test(test_routes SOURCES test_routes.c LIBS idmat_api)
set_property(TEST test_routes APPEND PROPERTY ENVIRONMENT
  "IDMAT_OPENAPI=${PROJECT_SOURCE_DIR}/openapi/openapi.yaml")

# The work pool that runs uploads and large JSON bodies (api/work_pool.h), with blocking handlers.
idmat_unit_test(test_work_pool SOURCES test_work_pool.c LIBS idmat_api)
