# idmat_server: the process (config, log, HTTP glue, subcommands); the only <microhttpd.h> user.
add_library(idmat_server STATIC)
target_sources(idmat_server PRIVATE config.c args.c log.c http.c serve.c healthcheck.c token_cmd.c)
# `idmatd derive`: the derivative pipeline on a file (imaging/img_derive.h).
target_sources(idmat_server PRIVATE derive_cmd.c)
# `idmatd gc` and `idmatd check`, and the periodic gc of `idmatd serve` (srv_gc.h).
target_sources(idmat_server PRIVATE gc_cmd.c check_cmd.c)
# `idmatd import` and `idmatd export`: whole data sets offline (api/api_dataset.h).
target_sources(idmat_server PRIVATE dataset_cmd.c)
# `idmatd backup`: an online copy of a data directory (db/db_backup.h).
target_sources(idmat_server PRIVATE backup_cmd.c)
# `idmatd migrate`: an SQLite installation into PostgreSQL and S3 (db/db_migrate.h).
target_sources(idmat_server PRIVATE migrate_cmd.c)
target_include_directories(idmat_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(idmat_server PRIVATE IDMAT_VERSION="${PROJECT_VERSION}")
target_link_libraries(idmat_server PUBLIC idmat_flags idmat_api PkgConfig::MHD Threads::Threads)

add_executable(idmatd main.c)
target_compile_definitions(idmatd PRIVATE IDMAT_VERSION="${PROJECT_VERSION}")
target_link_libraries(idmatd PRIVATE idmat_server)
install(TARGETS idmatd RUNTIME DESTINATION bin)
