# Fuzz targets. With IDMAT_FUZZ (clang) each is a libFuzzer binary:
#   cmake -S . -B build-fuzz -DCMAKE_C_COMPILER=clang -DIDMAT_FUZZ=ON && cmake --build build-fuzz
#   build-fuzz/tests/fuzz/fuzz_index tests/fuzz/corpus/index -max_total_time=60
# or all of them, SECONDS each, from copies of their corpora: tests/fuzz/run.sh [SECONDS].
# Without it each is linked with replay.c and run over its seed corpus as a ctest test, so
# every build (the sanitizer build too) exercises the targets.
function(idmat_fuzz_target name corpus)
  add_executable(${name} ${name}.c)
  target_link_libraries(${name} PRIVATE idmat_flags ${ARGN})
  if(IDMAT_FUZZ)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(${name} PRIVATE replay.c)
    file(GLOB seeds CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${corpus}/*)
    add_test(NAME ${name} COMMAND ${name} ${seeds})
    set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT 60)
  endif()
endfunction()

idmat_fuzz_target(fuzz_index index idmat_model PkgConfig::CJSON)
idmat_fuzz_target(fuzz_route route idmat_api)
idmat_fuzz_target(fuzz_json json idmat_model)
idmat_fuzz_target(fuzz_openconfig openconfig idmat_model PkgConfig::CJSON)
idmat_fuzz_target(fuzz_image image idmat_imaging)
idmat_fuzz_target(fuzz_archive archive idmat_dataset)
# fuzz_fd.h: memfd_create is a GNU extension.
target_compile_definitions(fuzz_image PRIVATE _GNU_SOURCE)
target_compile_definitions(fuzz_archive PRIVATE _GNU_SOURCE)
# The header parsers are static in api/util.c, api/images.c and server/log.c: the target's
# sources include those files (their other definitions replace the library's copies).
idmat_fuzz_target(fuzz_headers headers idmat_api)
target_sources(fuzz_headers PRIVATE fuzz_headers_range.c fuzz_headers_log.c)
target_include_directories(fuzz_headers PRIVATE ${PROJECT_SOURCE_DIR}/server)
