# idmat_embed(OUT MODE migrations|blob INPUTS files... [SYMBOL name]): generate OUT at build time.
function(idmat_embed out)
  cmake_parse_arguments(E "" "MODE;SYMBOL" "INPUTS" ${ARGN})
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DOUT=${out} -DMODE=${E_MODE} -DSYMBOL=${E_SYMBOL}
            "-DINPUTS=${E_INPUTS}" -P ${PROJECT_SOURCE_DIR}/cmake/embed.cmake
    DEPENDS ${E_INPUTS} ${PROJECT_SOURCE_DIR}/cmake/embed.cmake
    COMMENT "Embedding ${out}" VERBATIM)
endfunction()
