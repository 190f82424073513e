# Tests on real engines started by the project's own scripts (label s3: a single-node Ceph RGW,
# label pg: a throwaway PostgreSQL 15 cluster). Each engine is a fixture: its script's start is
# FIXTURES_SETUP, its stop FIXTURES_CLEANUP (run also when a test failed), in a directory of the
# build tree. `make test-s3` runs both labels (see the Makefile for why `make test` does not).
# IDMAT_S3_DIR and IDMAT_PG_DIR, the engines' directories, are set in tests/CMakeLists.txt.

if(TARGET idmat_s3)
  add_test(NAME s3_server_start COMMAND ${PROJECT_SOURCE_DIR}/scripts/test-s3.sh start ${IDMAT_S3_DIR})
  set_tests_properties(s3_server_start PROPERTIES LABELS s3 FIXTURES_SETUP s3_server TIMEOUT 600)
  add_test(NAME s3_server_stop COMMAND ${PROJECT_SOURCE_DIR}/scripts/test-s3.sh stop ${IDMAT_S3_DIR})
  set_tests_properties(s3_server_stop PROPERTIES LABELS s3 FIXTURES_CLEANUP s3_server TIMEOUT 60)

  add_executable(test_s3 test_s3.c)
  target_include_directories(test_s3 PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(test_s3 PRIVATE idmat_flags idmat_s3 idmat_db PkgConfig::CMOCKA
    PkgConfig::CURL Threads::Threads)
  add_test(NAME test_s3 COMMAND test_s3)
  set_tests_properties(test_s3 PROPERTIES LABELS s3 FIXTURES_REQUIRED s3_server TIMEOUT 300
    ENVIRONMENT "IDMAT_S3_ENV=${IDMAT_S3_DIR}/env")

  # The S3 blob store behind the db_blob_* API (db/blobs_s3.c), white-box where it looks into
  # the bucket behind the store's back.
  add_executable(test_s3_store test_s3_store.c)
  target_include_directories(test_s3_store PRIVATE ${PROJECT_SOURCE_DIR}/tests
    ${PROJECT_SOURCE_DIR}/db)
  target_link_libraries(test_s3_store PRIVATE idmat_flags idmat_db PkgConfig::SQLITE
    PkgConfig::CMOCKA Threads::Threads)
  add_test(NAME test_s3_store COMMAND test_s3_store)
  set_tests_properties(test_s3_store PROPERTIES LABELS s3 FIXTURES_REQUIRED s3_server TIMEOUT 300
    ENVIRONMENT "IDMAT_S3_ENV=${IDMAT_S3_DIR}/env")

  # The real daemon with --blobs s3://... (tests/http/harness.h).
  add_executable(test_http_s3 test_http_s3.c ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
  target_include_directories(test_http_s3 PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
  target_link_libraries(test_http_s3 PRIVATE idmat_test_fixtures idmat_imaging PkgConfig::PNG
    PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS)
  target_compile_options(test_http_s3 PRIVATE -Wno-missing-field-initializers)
  add_dependencies(test_http_s3 idmatd)
  add_test(NAME test_http_s3 COMMAND test_http_s3)
  set_tests_properties(test_http_s3 PROPERTIES LABELS s3 FIXTURES_REQUIRED s3_server
    TIMEOUT 300 ENVIRONMENT "IDMAT_S3_ENV=${IDMAT_S3_DIR}/env;IDMATD_BIN=$<TARGET_FILE:idmatd>")
endif()

if(PQ_FOUND) # pkg_check_modules(PQ ...) in tests/CMakeLists.txt
  add_test(NAME pg_server_start
    COMMAND ${PROJECT_SOURCE_DIR}/scripts/test-postgres.sh start ${IDMAT_PG_DIR})
  set_tests_properties(pg_server_start PROPERTIES LABELS pg FIXTURES_SETUP pg_server TIMEOUT 600)
  add_test(NAME pg_server_stop
    COMMAND ${PROJECT_SOURCE_DIR}/scripts/test-postgres.sh stop ${IDMAT_PG_DIR})
  set_tests_properties(pg_server_stop PROPERTIES LABELS pg FIXTURES_CLEANUP pg_server TIMEOUT 60)

  add_executable(test_pg test_pg.c)
  target_link_libraries(test_pg PRIVATE idmat_flags PkgConfig::CMOCKA PkgConfig::PQ)
  add_test(NAME test_pg COMMAND test_pg)
  set_tests_properties(test_pg PROPERTIES LABELS pg FIXTURES_REQUIRED pg_server TIMEOUT 120
    ENVIRONMENT "IDMAT_PG_ENV=${IDMAT_PG_DIR}/env;IDMAT_MIGRATIONS=${PROJECT_SOURCE_DIR}/migrations;IDMAT_PG_MIGRATIONS=${PROJECT_SOURCE_DIR}/migrations/postgres")

  add_executable(test_dbq_pg test_dbq_pg.c)
  target_include_directories(test_dbq_pg PRIVATE ${PROJECT_SOURCE_DIR}/db
    ${PROJECT_SOURCE_DIR}/tests/unit/db)
  target_link_libraries(test_dbq_pg PRIVATE idmat_flags idmat_db PkgConfig::CMOCKA
    Threads::Threads)
  add_test(NAME test_dbq_pg COMMAND test_dbq_pg)
  set_tests_properties(test_dbq_pg PROPERTIES LABELS pg FIXTURES_REQUIRED pg_server TIMEOUT 120
    ENVIRONMENT "IDMAT_PG_ENV=${IDMAT_PG_DIR}/env")

  # a daemon on PostgreSQL outlives its server's restart (a cluster of the test's own)
  add_test(NAME test_pg_restart COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_pg_restart.sh
    $<TARGET_FILE:idmatd> ${PROJECT_SOURCE_DIR}/scripts ${CMAKE_CURRENT_BINARY_DIR}/pg-restart)
  set_tests_properties(test_pg_restart PROPERTIES LABELS pg TIMEOUT 180)

  # the leases of db/lease.c on PostgreSQL: tests/unit/db/test_lease.c with IDMAT_PG_ENV set
  add_executable(test_lease_pg ${PROJECT_SOURCE_DIR}/tests/unit/db/test_lease.c)
  target_include_directories(test_lease_pg PRIVATE ${PROJECT_SOURCE_DIR}/db
    ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_lease_pg PRIVATE idmat_flags idmat_db PkgConfig::CMOCKA
    Threads::Threads)
  add_test(NAME test_lease_pg COMMAND test_lease_pg)
  set_tests_properties(test_lease_pg PROPERTIES LABELS pg FIXTURES_REQUIRED pg_server TIMEOUT 120
    ENVIRONMENT "IDMAT_PG_ENV=${IDMAT_PG_DIR}/env")
else()
  message(STATUS "libpq not found: the pg tests are left out (scripts/install-deps.sh adds it)")
endif()

# `idmatd migrate`: an installation built by the SQLite daemon moved into PostgreSQL and S3, then
# served from there (both engines; the harness for the daemons, db_migrate itself for the runs
# killed on purpose).
if(PQ_FOUND AND TARGET idmat_s3)
  add_executable(test_migrate test_migrate.c ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
  target_include_directories(test_migrate PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
  target_link_libraries(test_migrate PRIVATE idmat_test_harness idmat_db idmat_imaging
    PkgConfig::PQ PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS)
  target_compile_options(test_migrate PRIVATE -Wno-missing-field-initializers)
  add_dependencies(test_migrate idmatd)
  add_test(NAME test_migrate COMMAND test_migrate)
  set_tests_properties(test_migrate PROPERTIES LABELS "pg;s3"
    FIXTURES_REQUIRED "pg_server;s3_server" TIMEOUT 300
    ENVIRONMENT "IDMAT_PG_ENV=${IDMAT_PG_DIR}/env;IDMAT_S3_ENV=${IDMAT_S3_DIR}/env;IDMATD_BIN=$<TARGET_FILE:idmatd>")
endif()
