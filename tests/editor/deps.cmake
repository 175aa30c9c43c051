# The editor's tests link the editor library (everything but main()); the GL tests run the
# cathflow-editor executable under Xvfb, so it must be built first.
set(CATHFLOW_TEST_LIBS cathflow_editor_lib)
cmake_language(DEFER CALL add_dependencies editor_gl_tests cathflow-editor)
