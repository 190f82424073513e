# idmat_api: REST resources and the route table; no SQL, no pixels, no HTTP library.
idmat_embed(${CMAKE_CURRENT_BINARY_DIR}/openapi_embedded.c MODE blob SYMBOL api_openapi_yaml
  INPUTS ${PROJECT_SOURCE_DIR}/openapi/openapi.yaml)
idmat_embed(${CMAKE_CURRENT_BINARY_DIR}/schema_embedded.c MODE blob SYMBOL api_index_schema
  INPUTS ${PROJECT_SOURCE_DIR}/openapi/material-index.schema.json)

add_library(idmat_api STATIC)
target_sources(idmat_api PRIVATE routes.c handle.c catalog.c auth.c problem.c system.c util.c projects.c changes.c search.c tokens.c upload.c images.c derive.c metrics.c derive_pool.c
  work_pool.c
  entities.c index.c render.c image_check.c dataset.c dataset_import.c dataset_export.c
  ${CMAKE_CURRENT_BINARY_DIR}/openapi_embedded.c ${CMAKE_CURRENT_BINARY_DIR}/schema_embedded.c)
target_include_directories(idmat_api PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_api PUBLIC idmat_flags idmat_db idmat_model idmat_imaging
  idmat_dataset idmat_web PkgConfig::CJSON)
