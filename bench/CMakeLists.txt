# Benchmarks: programs that print figures, built with everything else so that they keep
# compiling, never run as ctest tests (timings are not assertions). See bench/README.md.
pkg_check_modules(BENCH_CURL IMPORTED_TARGET libcurl)
if(BENCH_CURL_FOUND)
  # what the programs share: fail/clock, our own idmatd on a temp dir, libcurl plumbing
  add_library(idmat_bench_util STATIC bench_util.c)
  target_include_directories(idmat_bench_util PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(idmat_bench_util PUBLIC idmat_flags PkgConfig::BENCH_CURL)

  add_executable(idmat_bench idmat_bench.c)
  target_link_libraries(idmat_bench PRIVATE idmat_bench_util PkgConfig::CJSON)
  # the idmatd of this build, started when no --url is given
  target_compile_definitions(idmat_bench PRIVATE IDMATD_DEFAULT_BIN="$<TARGET_FILE:idmatd>")

  # search latency over a generated catalogue (1 000 000 materials), made through db/ directly
  add_executable(search_bench search_bench.c)
  target_link_libraries(search_bench PRIVATE idmat_bench_util idmat_api m)
  target_compile_definitions(search_bench PRIVATE IDMATD_DEFAULT_BIN="$<TARGET_FILE:idmatd>")

  # texture uploads against a plain libjpeg decode of the same files
  add_executable(upload_bench upload_bench.c)
  target_link_libraries(upload_bench PRIVATE idmat_bench_util PkgConfig::JPEG m)
  target_compile_definitions(upload_bench PRIVATE IDMATD_DEFAULT_BIN="$<TARGET_FILE:idmatd>")

  # whole data sets: import, re-import and export against a 2-thread decode and zip -0 -r
  add_executable(dataset_bench dataset_bench.c)
  target_link_libraries(dataset_bench PRIVATE idmat_bench_util PkgConfig::JPEG PkgConfig::CJSON
    Threads::Threads m)
  target_compile_definitions(dataset_bench PRIVATE IDMATD_DEFAULT_BIN="$<TARGET_FILE:idmatd>")
endif()

# S3 client PUT/GET throughput against curl --aws-sigv4 (bench/s3_bench.sh starts the RGW)
if(BENCH_CURL_FOUND AND TARGET idmat_s3)
  add_executable(s3_bench s3_bench.c)
  target_include_directories(s3_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(s3_bench PRIVATE idmat_bench_util idmat_s3 idmat_db)
endif()
