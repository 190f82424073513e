# idmat_db: persistence (SQLite), migrations, blob store, tokens. The only folder with SQL.
file(GLOB IDMAT_MIGRATIONS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/migrations/*.sql)
idmat_embed(${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.c MODE migrations
  INPUTS ${IDMAT_MIGRATIONS})

add_library(idmat_db STATIC)
target_sources(idmat_db PRIVATE backup.c db.c store.c tokens.c sha256.c blobs.c blobs_gc.c images.c derivatives.c changes.c search.c dataset.c
  ${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.c)
# The S3 blob store (blobs_s3.c) on the S3 client (s3.c, db_s3.h).
target_sources(idmat_db PRIVATE s3.c blobs_s3.c)
target_include_directories(idmat_db PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_db PUBLIC idmat_flags Threads::Threads PkgConfig::NETTLE
  PkgConfig::S3_CURL PRIVATE PkgConfig::SQLITE)

# idmat_s3: the S3 client alone (db_s3.h), for its tests and bench/s3_bench.
add_library(idmat_s3 INTERFACE)
target_link_libraries(idmat_s3 INTERFACE idmat_db)
