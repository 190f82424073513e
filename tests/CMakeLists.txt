# Test suite: every test is a ctest test with a label (unit, http, fault, fuzz, lint).
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka>=1.1)
pkg_check_modules(CURL REQUIRED IMPORTED_TARGET libcurl)

# idmat_unit_test(NAME SOURCES... LIBS libs...): a cmocka program registered with label "unit".
function(idmat_unit_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE idmat_flags PkgConfig::CMOCKA ${T_LIBS})
  add_test(NAME ${name} COMMAND ${name})
  set(labels unit ${T_LABELS})
  set_tests_properties(${name} PROPERTIES LABELS "${labels}" TIMEOUT 120
    ENVIRONMENT "IDMAT_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}")
endfunction()

add_subdirectory(unit)
add_subdirectory(http)
add_subdirectory(fuzz)

# The OpenAPI document must pass the linter (tests/tools, installed by `make tools`).
set(IDMAT_TOOLS ${PROJECT_SOURCE_DIR}/tests/tools/node_modules/.bin)
add_test(NAME lint_openapi
  COMMAND ${IDMAT_TOOLS}/redocly lint --config ${PROJECT_SOURCE_DIR}/openapi/redocly.yaml
          ${PROJECT_SOURCE_DIR}/openapi/openapi.yaml)
set_tests_properties(lint_openapi PROPERTIES LABELS lint TIMEOUT 120
  ENVIRONMENT "REDOCLY_TELEMETRY=off;REDOCLY_SUPPRESS_UPDATE_NOTICE=true")
