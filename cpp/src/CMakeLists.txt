# Modules in dependency order (DESIGN.md): a module only uses those listed before it.
set(SYLVA_MODULE_ORDER core io mapping machine sim perception localization planning control hardware mission)
foreach(module IN LISTS SYLVA_MODULE_ORDER)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()
