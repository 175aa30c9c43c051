# cathflow::nodes_io — DICOM (DCMTK), NIfTI (nifticlib), the phantom, mesh and mesh-series files,
# recorder/replayer. Every .cpp in this folder is part of the library.
find_package(DCMTK REQUIRED)
find_package(CGAL REQUIRED)
find_library(NIFTIIO_LIB niftiio REQUIRED)
find_library(ZNZ_LIB znz REQUIRED)
find_package(ZLIB REQUIRED)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(io SOURCES ${_src}
  PRIVATE_LIBS DCMTK::DCMTK CGAL::CGAL ${NIFTIIO_LIB} ${ZNZ_LIB} ZLIB::ZLIB
  PRIVATE_INCLUDES /usr/include/nifti)
