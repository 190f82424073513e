# idmat_db: persistence (SQLite), migrations, blob store, tokens. The only folder with SQL.
file(GLOB IDMAT_MIGRATIONS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/migrations/*.sql)
idmat_embed(${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.c MODE migrations
  INPUTS ${IDMAT_MIGRATIONS})

add_library(idmat_db STATIC)
target_sources(idmat_db PRIVATE backup.c db.c store.c tokens.c sha256.c blobs.c blobs_gc.c images.c derivatives.c changes.c search.c dataset.c lease.c
  ${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.c)
target_include_directories(idmat_db PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_db PUBLIC idmat_flags Threads::Threads PkgConfig::NETTLE
  PRIVATE PkgConfig::SQLITE)

# idmat_s3: the S3 client (db_s3.h) for the S3 blob store to come; nothing links it yet but its
# tests and bench/s3_bench. Built only where libcurl's headers are (install-deps.sh's test set).
pkg_check_modules(S3_CURL IMPORTED_TARGET libcurl>=7.75)
if(S3_CURL_FOUND)
  add_library(idmat_s3 STATIC s3.c)
  target_include_directories(idmat_s3 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(idmat_s3 PUBLIC idmat_flags Threads::Threads PkgConfig::S3_CURL
    PRIVATE idmat_db)
endif()
