# Writes OUT, a C++ file defining rivulet::build_commit(): the source tree's git commit
# (12 hex digits, "+dirty" when tracked files differ from it), or "unknown" outside a
# git checkout. Rewritten only when that changes, so that it rebuilds nothing else.
set(commit "unknown")
find_program(GIT git)
if(GIT)
  execute_process(COMMAND ${GIT} -C ${SRC} rev-parse --short=12 HEAD OUTPUT_VARIABLE head
                  RESULT_VARIABLE rc OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(rc EQUAL 0 AND head)
    set(commit "${head}")
    execute_process(COMMAND ${GIT} -C ${SRC} status --porcelain --untracked-files=no OUTPUT_VARIABLE dirty
                    RESULT_VARIABLE rc2 OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    if(rc2 EQUAL 0 AND dirty)
      set(commit "${commit}+dirty")
    endif()
  endif()
endif()
set(body "#include \"rivulet/core.h\"\nnamespace rivulet {\nconst char* build_commit() { return \"${commit}\"; }\nconst char* version() { return \"${VERSION}\"; }\n}  // namespace rivulet\n")
if(EXISTS ${OUT})
  file(READ ${OUT} old)
  if(old STREQUAL body)
    return()
  endif()
endif()
file(WRITE ${OUT} "${body}")
