# Extra libraries for nodes_registration_tests: DCMTK, to write small XA DICOM files with known
# positioner and detector tags.
find_package(DCMTK REQUIRED)
set(CATHFLOW_TEST_LIBS DCMTK::DCMTK)
