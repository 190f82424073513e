# idmat_db: persistence (SQLite, or PostgreSQL through libpq behind the same statement calls:
# dbq.h), migrations, blob store, tokens. The only folder with SQL.
file(GLOB IDMAT_MIGRATIONS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/migrations/*.sql)
idmat_embed(${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.c MODE migrations
  INPUTS ${IDMAT_MIGRATIONS})
file(GLOB IDMAT_PG_MIGRATIONS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/migrations/postgres/*.sql)
idmat_embed(${CMAKE_CURRENT_BINARY_DIR}/pg_migrations_embedded.c MODE migrations
  SYMBOL db_embedded_pg_migrations INPUTS ${IDMAT_PG_MIGRATIONS})
pkg_check_modules(PQ IMPORTED_TARGET libpq)
if(NOT PQ_FOUND)
  message(FATAL_ERROR "libpq not found: run scripts/install-deps.sh (package libpq-dev)")
endif()

add_library(idmat_db STATIC)
target_sources(idmat_db PRIVATE backup.c db.c store.c tokens.c sha256.c blobs.c blobs_gc.c images.c derivatives.c changes.c search.c dataset.c dbq.c pg.c lease.c migrate.c
  ${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.c ${CMAKE_CURRENT_BINARY_DIR}/pg_migrations_embedded.c)
# The S3 blob store (blobs_s3.c) on the S3 client (s3.c, db_s3.h).
target_sources(idmat_db PRIVATE s3.c blobs_s3.c)
target_include_directories(idmat_db PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_db PUBLIC idmat_flags Threads::Threads PkgConfig::NETTLE
  PkgConfig::SQLITE PkgConfig::S3_CURL PRIVATE PkgConfig::PQ)

# idmat_s3: the S3 client alone (db_s3.h), for its tests and bench/s3_bench.
add_library(idmat_s3 INTERFACE)
target_link_libraries(idmat_s3 INTERFACE idmat_db)
