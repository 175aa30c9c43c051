# Extra libraries of the io tests: they write their own corpus of (broken) DICOM files with DCMTK.
find_package(DCMTK REQUIRED)
set(CATHFLOW_TEST_LIBS DCMTK::DCMTK)
