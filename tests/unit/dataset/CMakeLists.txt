pkg_check_modules(LIBARCHIVE_TEST REQUIRED IMPORTED_TARGET libarchive>=3.6)
pkg_check_modules(ZLIB_TEST REQUIRED IMPORTED_TARGET zlib)
idmat_unit_test(test_dataset_archive SOURCES test_archive.c
  LIBS idmat_dataset PkgConfig::LIBARCHIVE_TEST)
idmat_unit_test(test_dataset_hostile SOURCES test_archive_hostile.c
  LIBS idmat_dataset PkgConfig::LIBARCHIVE_TEST PkgConfig::ZLIB_TEST LABELS hostile)
