# Warnings for sylva's own targets (not for third-party headers, which come in as SYSTEM).
function(sylva_set_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
    -Wunused -Woverloaded-virtual -Wconversion -Wsign-conversion
    -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
  if(SYLVA_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
