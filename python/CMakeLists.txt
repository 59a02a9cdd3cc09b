# The Python module `difftop` (python/README.md): the package python/difftop/ plus its C++ core
# difftop._core, assembled in build/python/difftop/ (PYTHONPATH=build/python) and installed by
# `cmake --install build` into DIFFTOP_PYTHON_INSTALL_DIR under the prefix.
pybind11_add_module(difftop_python MODULE NO_EXTRAS  # NO_EXTRAS: no -flto (lld cannot link GCC's LTO objects)
  src/convert.cc
  src/env_bindings.cc
  src/env_workers.cc
  src/module.cc
  src/run_bindings.cc
)
set_target_properties(difftop_python PROPERTIES OUTPUT_NAME _core
                                                LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/difftop)
target_link_libraries(difftop_python PRIVATE difftop::apps)
# difftop.bench starts `difftop bench-cell` workers: the executable built beside the module.
add_dependencies(difftop_python difftop)
target_compile_definitions(difftop_python PRIVATE DIFFTOP_EXECUTABLE="$<TARGET_FILE:difftop>")

file(GLOB DIFFTOP_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/difftop/*.py)
set(copied)
foreach(src ${DIFFTOP_PYTHON_SOURCES})
  get_filename_component(name ${src} NAME)
  set(dst ${CMAKE_BINARY_DIR}/python/difftop/${name})
  add_custom_command(OUTPUT ${dst} COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${dst} DEPENDS ${src}
                     COMMENT "python/difftop/${name}")
  list(APPEND copied ${dst})
endforeach()
add_custom_target(difftop_python_files ALL DEPENDS ${copied})
add_dependencies(difftop_python difftop_python_files)

execute_process(COMMAND ${Python3_EXECUTABLE} -c
                        "import sysconfig; print('dist' if 'dist-packages' in sysconfig.get_path('platlib') else 'site')"
                OUTPUT_VARIABLE difftop_site OUTPUT_STRIP_TRAILING_WHITESPACE)
set(DIFFTOP_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/${difftop_site}-packages"
    CACHE STRING "Where `cmake --install` puts the package difftop, relative to CMAKE_INSTALL_PREFIX")
install(TARGETS difftop_python LIBRARY DESTINATION ${DIFFTOP_PYTHON_INSTALL_DIR}/difftop)
install(FILES ${DIFFTOP_PYTHON_SOURCES} DESTINATION ${DIFFTOP_PYTHON_INSTALL_DIR}/difftop)
install(TARGETS difftop RUNTIME DESTINATION bin)
