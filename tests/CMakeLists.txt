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

# Where the HTTP tests record their exchanges for the contract check below.
set(IDMAT_CONTRACT_LOG ${CMAKE_BINARY_DIR}/contract-log)

# The throwaway engines that tests/s3 starts as fixtures (s3_server: a Ceph RGW when idmat_s3
# is built; pg_server: PostgreSQL 15 when libpq is there), in directories of the build tree;
# the HTTP suite's _pgs3 copies (tests/http) run on both.
set(IDMAT_S3_DIR ${CMAKE_CURRENT_BINARY_DIR}/s3/rgw)
set(IDMAT_PG_DIR ${CMAKE_CURRENT_BINARY_DIR}/s3/pg)
pkg_check_modules(PQ IMPORTED_TARGET libpq)

add_subdirectory(unit)
add_subdirectory(http)
add_subdirectory(fuzz)
add_subdirectory(s3)

# The OpenAPI document must pass the linter (tests/tools, installed by `make tools`).
set(IDMAT_TOOLS ${PROJECT_SOURCE_DIR}/tests/tools/node_modules/.bin)
add_test(NAME lint_openapi
  COMMAND ${IDMAT_TOOLS}/redocly lint --config ${PROJECT_SOURCE_DIR}/openapi/redocly.yaml
          ${PROJECT_SOURCE_DIR}/openapi/openapi.yaml)
set_tests_properties(lint_openapi PROPERTIES LABELS lint TIMEOUT 120
  ENVIRONMENT "REDOCLY_TELEMETRY=off;REDOCLY_SUPPRESS_UPDATE_NOTICE=true")

# The contract against the server (label contract). contract_log_reset empties the recording
# directory before the first HTTP test (FIXTURES_SETUP); every HTTP test requires the fixture;
# contract_responses (FIXTURES_CLEANUP) runs after the last of them, also with -j, and checks
# every recorded response against its operation in openapi.yaml: status listed, required headers
# present, body valid. It fails on an empty recording.
find_program(IDMAT_NODE node) # not REQUIRED: `make run` configures without npm's tools
if(NOT IDMAT_NODE)
  set(IDMAT_NODE node)
endif()
add_test(NAME contract_log_reset
  COMMAND sh -c "rm -rf '${IDMAT_CONTRACT_LOG}' && mkdir -p '${IDMAT_CONTRACT_LOG}'")
set_tests_properties(contract_log_reset PROPERTIES LABELS contract FIXTURES_SETUP contract_log)
add_test(NAME contract_responses
  COMMAND ${IDMAT_NODE} ${PROJECT_SOURCE_DIR}/tests/tools/check-contract.mjs
          --openapi ${PROJECT_SOURCE_DIR}/openapi/openapi.yaml
          --work ${CMAKE_CURRENT_BINARY_DIR}/contract ${IDMAT_CONTRACT_LOG})
set_tests_properties(contract_responses PROPERTIES LABELS contract TIMEOUT 300
  FIXTURES_CLEANUP contract_log
  ENVIRONMENT "REDOCLY_TELEMETRY=off;REDOCLY_SUPPRESS_UPDATE_NOTICE=true")

# A dealer's client generated from the contract (openapi-typescript) must compile under
# tsc --strict, without casts that would hide a missing type (tests/contract/dealer.ts).
add_test(NAME contract_typescript
  COMMAND ${IDMAT_NODE} ${PROJECT_SOURCE_DIR}/tests/tools/check-dealer.mjs
          --openapi ${PROJECT_SOURCE_DIR}/openapi/openapi.yaml
          --dealer ${PROJECT_SOURCE_DIR}/tests/contract/dealer.ts
          --work ${CMAKE_CURRENT_BINARY_DIR}/contract-ts)
set_tests_properties(contract_typescript PROPERTIES LABELS contract TIMEOUT 300)

# The web catalog in a real browser (tests/browser): headless Chromium driven by playwright-core
# (web/package-lock.json) against a real idmatd with a fixture project. Skipped (exit 77) only
# where no Chromium is installed (scripts/install-deps.sh installs Debian's). Its screenshots go
# to build/screenshots; docs/ holds the copies the README shows.
if(IDMAT_CATALOG)
  add_test(NAME browser_catalog
    COMMAND ${IDMAT_NODE} --test-reporter=spec ${PROJECT_SOURCE_DIR}/tests/browser/catalog.test.mjs
            --idmatd $<TARGET_FILE:idmatd> --shots ${CMAKE_BINARY_DIR}/screenshots)
  set_tests_properties(browser_catalog PROPERTIES LABELS browser TIMEOUT 240 SKIP_RETURN_CODE 77
    PROCESSORS 2)
endif()
