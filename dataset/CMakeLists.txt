# idmat_dataset: data-set archives (zip, tar, tar.gz) read and written as streams, on libarchive.
# No HTTP, no SQL; depends on imaging (file names) and model (names).
pkg_check_modules(LIBARCHIVE REQUIRED IMPORTED_TARGET libarchive>=3.6)

add_library(idmat_dataset STATIC)
target_sources(idmat_dataset PRIVATE archive.c)
target_include_directories(idmat_dataset PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(idmat_dataset PUBLIC idmat_flags idmat_imaging idmat_model
  PRIVATE PkgConfig::LIBARCHIVE)
