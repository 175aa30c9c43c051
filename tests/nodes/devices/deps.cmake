# Extra libraries for nodes_devices_tests: the tests call the folder's reusable readers and
# algorithms (wfdb, qrs_detector, ecgsyn, cardiac_phase, ecg_record, xa_cine) directly.
set(CATHFLOW_TEST_LIBS cathflow::nodes_devices)
