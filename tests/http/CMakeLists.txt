# HTTP tests: each starts the real idmatd (IDMATD_BIN) on port 0 with a temporary data dir.
add_library(idmat_test_harness STATIC harness.c)
target_include_directories(idmat_test_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_test_harness PUBLIC idmat_flags PkgConfig::CMOCKA PkgConfig::CURL
  PkgConfig::CJSON)

# idmat_http_test(NAME SOURCES... [LABELS ...])
function(idmat_http_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE idmat_test_harness)
  add_dependencies(${name} idmatd)
  add_test(NAME ${name} COMMAND ${name})
  set(labels http ${T_LABELS})
  set_tests_properties(${name} PROPERTIES LABELS "${labels}" TIMEOUT 300
    ENVIRONMENT "IDMATD_BIN=$<TARGET_FILE:idmatd>;IDMAT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

idmat_http_test(test_http_basics SOURCES test_basics.c)
idmat_http_test(test_http_lifecycle SOURCES test_lifecycle.c LABELS fault)
