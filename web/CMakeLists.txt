# idmat_web: the web catalog (web/src), bundled with esbuild at build time from package.json and
# package-lock.json (npm ci), and turned into a C source of byte arrays (build.mjs) that
# api/catalog.c serves. With -DIDMAT_CATALOG=OFF (no Node.js) the table is empty and / is 404.
add_library(idmat_web STATIC)
target_include_directories(idmat_web PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_web PRIVATE idmat_flags)
set(out ${CMAKE_CURRENT_BINARY_DIR}/catalog_assets.c)
if(IDMAT_CATALOG)
  find_program(IDMAT_NPM npm REQUIRED)
  find_program(IDMAT_NODE_WEB node REQUIRED)
  set(modules ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/.package-lock.json)
  add_custom_command(OUTPUT ${modules}
    COMMAND ${IDMAT_NPM} ci --no-audit --no-fund --loglevel=error
    COMMAND ${CMAKE_COMMAND} -E touch ${modules}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
    COMMENT "Installing the catalog's npm packages (web/package-lock.json)" VERBATIM)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*)
  add_custom_command(OUTPUT ${out}
    COMMAND ${IDMAT_NODE_WEB} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs --out ${out}
            --dist ${CMAKE_CURRENT_BINARY_DIR}/dist
    DEPENDS ${modules} ${sources} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs
    COMMENT "Bundling the web catalog" VERBATIM)
else()
  file(WRITE ${out} "/* IDMAT_CATALOG=OFF: no catalog. */\n#include \"catalog.h\"\n\n"
    "const struct catalog_asset catalog_assets[1] = {{0}};\nconst size_t catalog_assets_count = 0;\n")
endif()
target_sources(idmat_web PRIVATE ${out})
