# idmat_model: the IDM-3D rules as pure functions (no I/O).
add_library(idmat_model STATIC)
target_sources(idmat_model PRIVATE name.c report.c entity.c index.c patch.c util.c idm_json.c
  render.c gltf.c openconfig.c)
target_include_directories(idmat_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_model PUBLIC idmat_flags PkgConfig::CJSON m)
