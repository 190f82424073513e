# HTTP tests: each starts the real idmatd (IDMATD_BIN) on port 0 with a temporary data dir.
add_library(idmat_test_harness STATIC harness.c backend.c)
# A sanitized build runs several times slower: the client's timeout (in the harness) and ctest's
# scale with it, so that a bound stays a bound and not a race with the machine's load.
if(IDMAT_SANITIZE)
  set(IDMAT_TEST_SLOWDOWN 3)
else()
  set(IDMAT_TEST_SLOWDOWN 1)
endif()
target_compile_definitions(idmat_test_harness PRIVATE IDMAT_TEST_SLOWDOWN=${IDMAT_TEST_SLOWDOWN})
target_include_directories(idmat_test_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(idmat_test_harness PUBLIC idmat_flags PkgConfig::CMOCKA PkgConfig::CURL
  PkgConfig::CJSON Threads::Threads PRIVATE PkgConfig::SQLITE)
# The backend mode (harness.h) makes a database per data directory on the test cluster.
if(PQ_FOUND)
  target_link_libraries(idmat_test_harness PRIVATE PkgConfig::PQ)
  target_compile_definitions(idmat_test_harness PRIVATE IDMAT_TEST_HAVE_PQ=1)
endif()

# The whole suite runs a second time on PostgreSQL + S3 (the backend mode of harness.h) where
# both engines can be started: each test NAME gets a copy NAME_pgs3 (label pgs3), registered
# at the end of this file from the list kept here.
if(TARGET idmat_s3 AND PQ_FOUND)
  set(IDMAT_PGS3 ON)
  set(IDMAT_PGS3_ENV
    "IDMAT_TEST_BACKEND=pgs3;IDMAT_PG_ENV=${IDMAT_PG_DIR}/env;IDMAT_S3_ENV=${IDMAT_S3_DIR}/env")
else()
  set(IDMAT_PGS3 OFF)
  message(STATUS "the HTTP suite on PostgreSQL + S3 (label pgs3) is left out: it needs libpq and "
    "the S3 blob store (scripts/install-deps.sh)")
endif()
# idmat_http_suite(NAME COMMAND...): the test NAME, added with that command, is part of the suite.
function(idmat_http_suite name)
  set_property(GLOBAL APPEND PROPERTY IDMAT_HTTP_SUITE ${name})
  set_property(GLOBAL PROPERTY IDMAT_HTTP_COMMAND_${name} ${ARGN})
endfunction()

# Seconds an HTTP test program may run (times the slowdown above); tests/valgrind.sh raises it,
# since every daemon runs 20 to 50 times slower under valgrind.
set(IDMAT_HTTP_TIMEOUT 300 CACHE STRING "ctest TIMEOUT of each HTTP test program")
math(EXPR IDMAT_HTTP_TIMEOUT_SCALED "${IDMAT_HTTP_TIMEOUT} * ${IDMAT_TEST_SLOWDOWN}")

# idmat_http_test(NAME SOURCES... [LABELS ...])
function(idmat_http_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE idmat_test_harness)
  add_dependencies(${name} idmatd)
  add_test(NAME ${name} COMMAND ${name})
  idmat_http_suite(${name} ${name})
  set(labels http ${T_LABELS})
  # Every exchange is recorded into IDMAT_CONTRACT_LOG for contract_responses (tests/CMakeLists.txt),
  # which the fixture runs after the last HTTP test.
  set_tests_properties(${name} PROPERTIES LABELS "${labels}" TIMEOUT ${IDMAT_HTTP_TIMEOUT_SCALED}
    FIXTURES_REQUIRED contract_log
    ENVIRONMENT "IDMATD_BIN=$<TARGET_FILE:idmatd>;IDMAT_SOURCE_DIR=${PROJECT_SOURCE_DIR};IDMAT_CONTRACT_LOG=${IDMAT_CONTRACT_LOG}")
endfunction()

idmat_http_test(test_http_basics SOURCES test_basics.c)
idmat_http_test(test_http_catalog SOURCES test_catalog.c)
idmat_http_test(test_http_lifecycle SOURCES test_lifecycle.c LABELS fault)
idmat_http_test(test_http_authz_matrix SOURCES test_authz_matrix.c)
target_link_libraries(test_http_authz_matrix PRIVATE idmat_api)
idmat_http_test(test_http_auth SOURCES test_auth.c)
idmat_http_test(test_http_cors_tls SOURCES test_cors_tls.c)

# The data model over REST: projects, the four kinds of entity, the index and its JSON Schema
# (checked with ajv from tests/tools), and the JSON body and database limits.
add_library(idmat_test_fixtures STATIC fixtures.c)
target_link_libraries(idmat_test_fixtures PUBLIC idmat_test_harness)
idmat_http_test(test_http_projects SOURCES test_projects.c)
target_link_libraries(test_http_projects PRIVATE idmat_test_fixtures)
idmat_http_test(test_http_entities SOURCES test_entities.c)
target_link_libraries(test_http_entities PRIVATE idmat_test_fixtures)
idmat_http_test(test_http_index SOURCES test_index.c)
target_link_libraries(test_http_index PRIVATE idmat_test_fixtures)
idmat_http_test(test_http_limits SOURCES test_limits.c LABELS fault)
target_link_libraries(test_http_limits PRIVATE idmat_test_fixtures PkgConfig::SQLITE)
idmat_http_test(test_http_store_cmds SOURCES test_store_cmds.c LABELS fault)
target_link_libraries(test_http_store_cmds PRIVATE PkgConfig::SQLITE)

# Texture images (uploads, refusals, serving, profiles, crash safety); the images are made at
# run time by the imaging tests' generator.
idmat_http_test(test_http_images SOURCES test_images.c ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c
  LABELS fault)
target_include_directories(test_http_images PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_images PRIVATE idmat_imaging PkgConfig::PNG PkgConfig::JPEG
  PkgConfig::WEBP PkgConfig::LCMS)
target_compile_options(test_http_images PRIVATE -Wno-missing-field-initializers)

# The material rules across entities and images (issue 9): metamaterial components, map
# warnings on read, Diffuse against the image mean, AlphaMap and Overlay; images from gen.c.
idmat_http_test(test_http_entities_rules SOURCES test_entities_rules.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_entities_rules PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_entities_rules PRIVATE idmat_test_fixtures idmat_imaging
  PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS)
target_compile_options(test_http_entities_rules PRIVATE -Wno-missing-field-initializers)

# `idmatd derive` (the derivative pipeline on a file): exit codes, output sizes and formats.
idmat_http_test(test_derive_cli SOURCES test_derive_cli.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c LABELS cli)
target_include_directories(test_derive_cli PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_derive_cli PRIVATE idmat_imaging PkgConfig::PNG PkgConfig::JPEG
  PkgConfig::WEBP PkgConfig::LCMS)
target_compile_options(test_derive_cli PRIVATE -Wno-missing-field-initializers)

# Derivatives over HTTP (issue 6): sizes, source pick, negotiation, ETags, pixels, single
# flight, the full queue, --warm, SIGTERM while parked. Images made at run time by gen.c.
idmat_http_test(test_http_derivatives SOURCES test_derivatives.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_derivatives PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_derivatives PRIVATE idmat_imaging PkgConfig::PNG PkgConfig::JPEG
  PkgConfig::WEBP PkgConfig::LCMS Threads::Threads m)
target_compile_options(test_http_derivatives PRIVATE -Wno-missing-field-initializers)

# Every route with every error kind, recorded for contract_responses (tests/CMakeLists.txt).
idmat_http_test(test_http_contract SOURCES test_contract.c LABELS contract)

# Stored is what was sent (issue 9): strict JSON bodies, %00 in the URL, the property test of
# round trips through Extensions.
idmat_http_test(test_http_json SOURCES test_json.c)
target_link_libraries(test_http_json PRIVATE idmat_test_fixtures m)

# Hostile clients: requests built to cost memory, slots or secrets (issue 10). Mounts a tmpfs
# for the full-disk case where it may.
idmat_http_test(test_http_hostile SOURCES test_hostile.c LABELS hostile)
# 32 writers, readers and slow clients on one project at once (no 5xx, no lost update)
idmat_http_test(test_http_load SOURCES test_load.c LABELS load)
target_link_libraries(test_http_load PRIVATE idmat_test_fixtures)
target_link_libraries(test_http_hostile PRIVATE idmat_test_fixtures)

# The harness's own proof (label harness, tests/http/harness.h): test_harness_proof, whose one
# test passes, against idmatd_test_hooks (idmatd plus the test-only faults of daemon_hooks.c; the
# real idmatd has none) must exit non-zero, for the reason named, whenever its daemon exits
# non-zero or reports a sanitizer error, even though the test ignores how the daemon stopped.
add_executable(idmatd_test_hooks ${PROJECT_SOURCE_DIR}/server/main.c daemon_hooks.c)
target_compile_definitions(idmatd_test_hooks PRIVATE IDMAT_VERSION="${PROJECT_VERSION}")
target_link_libraries(idmatd_test_hooks PRIVATE idmat_server)
add_executable(test_harness_proof test_harness_proof.c)
target_link_libraries(test_harness_proof PRIVATE idmat_test_harness)
add_dependencies(test_harness_proof idmatd_test_hooks)
set(IDMAT_EXPECT_FAILURE ${CMAKE_CURRENT_SOURCE_DIR}/expect-failure.sh)

# idmat_harness_test(NAME HOOK ARGS... [EXPECT_FAILURE must must_not] [ENV vars...])
function(idmat_harness_test name hook)
  cmake_parse_arguments(T "" "" "ARGS;EXPECT_FAILURE;ENV" ${ARGN})
  if(T_EXPECT_FAILURE)
    add_test(NAME ${name} COMMAND ${IDMAT_EXPECT_FAILURE} ${T_EXPECT_FAILURE}
      $<TARGET_FILE:test_harness_proof> ${T_ARGS})
  else()
    add_test(NAME ${name} COMMAND test_harness_proof ${T_ARGS})
  endif()
  set_tests_properties(${name} PROPERTIES LABELS harness TIMEOUT 120
    ENVIRONMENT "IDMATD_BIN=$<TARGET_FILE:idmatd_test_hooks>;IDMAT_TEST_HOOK=${hook};${T_ENV}")
endfunction()

# Controls: without a fault, and with the exit status declared, the program passes.
idmat_harness_test(harness_clean none)
idmat_harness_test(harness_expected_exit exit-3 ARGS expect=3)
# A daemon exiting 3 on SIGTERM fails the program, stopped by the test or left for the exit.
idmat_harness_test(harness_exit_status exit-3
  EXPECT_FAILURE "exited with status 3, want 0" "-")
idmat_harness_test(harness_exit_status_at_exit exit-3 ARGS leave
  EXPECT_FAILURE "exited with status 3, want 0" "-")
if(IDMAT_SANITIZE)
  # A leak fails it: by LeakSanitizer's exit status and its report, and by the report alone
  # when LeakSanitizer is told to exit 0.
  idmat_harness_test(harness_leak leak-on-exit
    EXPECT_FAILURE "ERROR: LeakSanitizer" "-")
  idmat_harness_test(harness_leak_report_only leak-on-exit ENV "LSAN_OPTIONS=exitcode=0"
    EXPECT_FAILURE "reported a sanitizer error" "exited with status")
else()
  # The same leak under valgrind, as tests/valgrind.sh runs every daemon
  # ($IDMAT_DAEMON_WRAPPER): memcheck's exit status fails the program.
  find_program(IDMAT_VALGRIND valgrind)
  if(IDMAT_VALGRIND)
    idmat_harness_test(harness_valgrind_leak leak-on-exit
      EXPECT_FAILURE "exited with status 99, want 0" "-"
      ENV "IDMAT_DAEMON_WRAPPER=${IDMAT_VALGRIND} --quiet --leak-check=full --errors-for-leak-kinds=definite,indirect --error-exitcode=99")
  endif()
endif()

# The backend mode's own proof (label harness; harness.h, "Backend mode"), against
# fake_idmatd.sh, which only logs how it was run: without the mode (no store flags, no skip),
# and with it on the real engines (stores made, shared, dropped; the skips).
add_executable(test_backend_proof test_backend_proof.c)
target_link_libraries(test_backend_proof PRIVATE idmat_test_harness)
if(PQ_FOUND)
  target_link_libraries(test_backend_proof PRIVATE PkgConfig::PQ)
  target_compile_definitions(test_backend_proof PRIVATE IDMAT_TEST_HAVE_PQ=1)
endif()
add_test(NAME harness_backend_local COMMAND test_backend_proof)
set_tests_properties(harness_backend_local PROPERTIES LABELS harness TIMEOUT 60
  ENVIRONMENT "IDMATD_BIN=${CMAKE_CURRENT_SOURCE_DIR}/fake_idmatd.sh")
if(IDMAT_PGS3)
  add_test(NAME harness_backend_pgs3 COMMAND test_backend_proof)
  set_tests_properties(harness_backend_pgs3 PROPERTIES LABELS "harness;pgs3" TIMEOUT 60
    FIXTURES_REQUIRED "pg_server;s3_server"
    ENVIRONMENT "IDMATD_BIN=${CMAKE_CURRENT_SOURCE_DIR}/fake_idmatd.sh;${IDMAT_PGS3_ENV}")
endif()

# README promises about images: If-Range, encoder flags in the ETag, 507 for an upload on a
# full disk (a tmpfs where it may be mounted).
idmat_http_test(test_http_image_promises SOURCES test_image_promises.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c LABELS fault)
target_include_directories(test_http_image_promises PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_image_promises PRIVATE idmat_test_fixtures idmat_imaging
  PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS)
target_compile_options(test_http_image_promises PRIVATE -Wno-missing-field-initializers)

# The derivative cache (--derive-cache-bytes, LRU, gc of stale settings and sources) and the
# caching headers and versioned URLs of images; images from gen.c, the database read with SQLite.
idmat_http_test(test_http_derive_cache SOURCES test_derive_cache.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_derive_cache PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_derive_cache PRIVATE idmat_imaging PkgConfig::PNG PkgConfig::JPEG
  PkgConfig::WEBP PkgConfig::LCMS PkgConfig::SQLITE)
target_compile_options(test_http_derive_cache PRIVATE -Wno-missing-field-initializers)

# Hostile images (point 4 of the hostile-clients issue): metadata bombs uploaded with a write
# token, the daemon's peak RSS bounded on upload and derivative; images from gen.c.
idmat_http_test(test_http_hostile_images SOURCES test_hostile_images.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c LABELS hostile)
target_include_directories(test_http_hostile_images PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_hostile_images PRIVATE idmat_imaging PkgConfig::PNG PkgConfig::JPEG
  PkgConfig::WEBP PkgConfig::LCMS m)
target_compile_options(test_http_hostile_images PRIVATE -Wno-missing-field-initializers)

# Hostile JSON (issue 10, point 5): bodies and stored documents that cost far more than their
# bytes as trees; each case bounds the daemon's peak RSS by its body or answer size.
idmat_http_test(test_http_hostile_json SOURCES test_hostile_json.c LABELS hostile)
target_link_libraries(test_http_hostile_json PRIVATE idmat_test_fixtures)

# What clients render: GET .../materials/{m}/resolved and .../gltf (the glTF-Validator from
# tests/tools run on the assets), the profile on envelopes; images from gen.c.
idmat_http_test(test_http_render SOURCES test_render.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_render PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_render PRIVATE idmat_test_fixtures idmat_imaging PkgConfig::PNG
  PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS m)
target_compile_options(test_http_render PRIVATE -Wno-missing-field-initializers)

# The change feed (incremental sync): a mirror replayed from it equals the index; tombstones,
# paging, 400s and the 410 after the gc pass pruned tombstones. Images from gen.c.
idmat_http_test(test_http_changes SOURCES test_changes.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_changes PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_changes PRIVATE idmat_test_fixtures idmat_imaging
  PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS)
target_compile_options(test_http_changes PRIVATE -Wno-missing-field-initializers)

# Search across projects (GET /v1/materials): filters, visibility, hits, stable pages, the
# index following every write, 400s. The thumbnail's image from gen.c.
idmat_http_test(test_http_search SOURCES test_search.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_search PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_search PRIVATE idmat_test_fixtures idmat_imaging
  PkgConfig::PNG PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS)
target_compile_options(test_http_search PRIVATE -Wno-missing-field-initializers)

# Uploads on their worker pool (--max-decodes, --upload-queue, --decode-wait): the HTTP thread
# stays free, a busy pool answers 503, SIGTERM answers what is queued and running.
idmat_http_test(test_http_uploads SOURCES test_uploads.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_uploads PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_uploads PRIVATE idmat_test_fixtures idmat_imaging PkgConfig::PNG
  PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS Threads::Threads)
target_compile_options(test_http_uploads PRIVATE -Wno-missing-field-initializers)

# Whole data sets (PUT/GET .../dataset, imports): report, re-import, atomicity, replace and
# merge, export round trip; the hostile archives apart (label hostile). Archives built with
# libarchive's writer, images made by gen.c.
pkg_check_modules(LIBARCHIVE_HTTP REQUIRED IMPORTED_TARGET libarchive>=3.6)
foreach(t dataset dataset_export dataset_hostile dataset_crash)
  idmat_http_test(test_http_${t} SOURCES test_${t}.c ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
  target_include_directories(test_http_${t} PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
  target_link_libraries(test_http_${t} PRIVATE idmat_imaging PkgConfig::PNG PkgConfig::JPEG
    PkgConfig::WEBP PkgConfig::LCMS PkgConfig::LIBARCHIVE_HTTP)
  target_compile_options(test_http_${t} PRIVATE -Wno-missing-field-initializers)
endforeach()
set_tests_properties(test_http_dataset_hostile PROPERTIES LABELS "http;hostile")
set_tests_properties(test_http_dataset_crash PROPERTIES LABELS "http;fault")

# Operations (point 5 of the reliability issue): /metrics as Prometheus text, the metrics scope,
# the JSON access log, and `idmatd backup` taken while a server writes, restored.
idmat_http_test(test_http_ops SOURCES test_ops.c ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c)
target_include_directories(test_http_ops PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_ops PRIVATE idmat_imaging PkgConfig::PNG PkgConfig::JPEG
  PkgConfig::WEBP PkgConfig::LCMS PkgConfig::LIBARCHIVE_HTTP m)
target_compile_options(test_http_ops PRIVATE -Wno-missing-field-initializers)

# Injected I/O faults (label fault): idmatd_faults is idmatd with the test-only shim of
# fault_inject.c (a SQLite VFS over the unix one, and write/fsync/syncfs/rename of our own code
# wrapped at link time), which fails on the command in $IDMAT_FAULT_FILE; the release idmatd has
# neither. test_faults_io runs against it; test_faults (SIGKILL rounds, a full tmpfs, a
# read-only data directory) against the real idmatd.
add_executable(idmatd_faults ${PROJECT_SOURCE_DIR}/server/main.c fault_inject.c)
target_compile_definitions(idmatd_faults PRIVATE IDMAT_VERSION="${PROJECT_VERSION}")
target_link_libraries(idmatd_faults PRIVATE idmat_server PkgConfig::SQLITE)
target_link_options(idmatd_faults PRIVATE
  -Wl,--wrap=write,--wrap=fsync,--wrap=syncfs,--wrap=rename)
foreach(t faults_io faults)
  idmat_http_test(test_http_${t} SOURCES test_${t}.c kill_writes.c
    ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c LABELS fault)
  target_include_directories(test_http_${t} PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
  target_link_libraries(test_http_${t} PRIVATE idmat_test_fixtures idmat_imaging PkgConfig::PNG
    PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS PkgConfig::LIBARCHIVE_HTTP Threads::Threads)
  target_compile_options(test_http_${t} PRIVATE -Wno-missing-field-initializers)
endforeach()
add_dependencies(test_http_faults_io idmatd_faults)
set_tests_properties(test_http_faults_io PROPERTIES ENVIRONMENT
  "IDMATD_BIN=$<TARGET_FILE:idmatd_faults>;IDMAT_SOURCE_DIR=${PROJECT_SOURCE_DIR};IDMAT_CONTRACT_LOG=${IDMAT_CONTRACT_LOG}")
# The tmpfs cases (full disk, read-only data directory) apart: where mounting is not permitted
# (no root, no CAP_SYS_ADMIN) the program exits 77 and ctest reports a skip.
add_test(NAME test_http_faults_disk COMMAND test_http_faults disk)
idmat_http_suite(test_http_faults_disk test_http_faults disk)
set_tests_properties(test_http_faults_disk PROPERTIES LABELS "http;fault" TIMEOUT ${IDMAT_HTTP_TIMEOUT_SCALED}
  SKIP_RETURN_CODE 77 FIXTURES_REQUIRED contract_log
  ENVIRONMENT "IDMATD_BIN=$<TARGET_FILE:idmatd>;IDMAT_SOURCE_DIR=${PROJECT_SOURCE_DIR};IDMAT_CONTRACT_LOG=${IDMAT_CONTRACT_LOG}")

# The bad-input suite (point 2 of the reliability issue): every route of api/routes.c times
# every hostile input that applies (label hostile); the route table is read with api_routes()
# so that a new route without a row fails. Image bombs from gen.c, hostile archives from
# dataset_util.h.
idmat_http_test(test_http_badinput SOURCES test_badinput.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c LABELS hostile)
target_include_directories(test_http_badinput PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_badinput PRIVATE idmat_api idmat_imaging PkgConfig::PNG
  PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS PkgConfig::LIBARCHIVE_HTTP)
target_compile_options(test_http_badinput PRIVATE -Wno-missing-field-initializers)

# Two nodes on one store (labels http, cluster): two idmatd serve on one data directory, and one
# node run as idmatd_faults (its blob writes held still on command) to die holding a lease.
idmat_http_test(test_http_cluster SOURCES test_cluster.c kill_writes.c
  ${PROJECT_SOURCE_DIR}/tests/unit/imaging/gen.c LABELS cluster)
target_include_directories(test_http_cluster PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/imaging)
target_link_libraries(test_http_cluster PRIVATE idmat_test_fixtures idmat_imaging PkgConfig::PNG
  PkgConfig::JPEG PkgConfig::WEBP PkgConfig::LCMS PkgConfig::LIBARCHIVE_HTTP Threads::Threads)
target_compile_options(test_http_cluster PRIVATE -Wno-missing-field-initializers)
add_dependencies(test_http_cluster idmatd_faults)
set_tests_properties(test_http_cluster PROPERTIES ENVIRONMENT
  "IDMATD_BIN=$<TARGET_FILE:idmatd>;IDMATD_FAULTS_BIN=$<TARGET_FILE:idmatd_faults>;IDMAT_SOURCE_DIR=${PROJECT_SOURCE_DIR};IDMAT_CONTRACT_LOG=${IDMAT_CONTRACT_LOG}")

# The suite again on PostgreSQL + S3: the same programs with IDMAT_TEST_BACKEND=pgs3 and the
# engines' env files, after the engines' fixtures have started them; labels pgs3 and the test's
# own. A program (or test) that cannot apply there says why and exits 77: a skip.
if(IDMAT_PGS3)
  get_property(suite GLOBAL PROPERTY IDMAT_HTTP_SUITE)
  foreach(t ${suite})
    get_property(command GLOBAL PROPERTY IDMAT_HTTP_COMMAND_${t})
    get_test_property(${t} LABELS labels)
    get_test_property(${t} ENVIRONMENT env)
    get_test_property(${t} TIMEOUT timeout)
    add_test(NAME ${t}_pgs3 COMMAND ${command})
    set_tests_properties(${t}_pgs3 PROPERTIES LABELS "pgs3;${labels}" TIMEOUT ${timeout}
      SKIP_RETURN_CODE 77 FIXTURES_REQUIRED "contract_log;pg_server;s3_server"
      ENVIRONMENT "${env};${IDMAT_PGS3_ENV}")
  endforeach()
endif()
