# Turns one SPIR-V binary into a C++ header holding it as a uint32_t array, so the renderer
# carries its shaders inside the library (no file lookup at run time).
#   cmake -DINPUT=x.spv -DOUTPUT=x.inc -DNAME=kXSpv -P embed_spirv.cmake
if(NOT INPUT OR NOT OUTPUT OR NOT NAME)
  message(FATAL_ERROR "embed_spirv.cmake needs INPUT, OUTPUT and NAME")
endif()
file(READ "${INPUT}" hex HEX)
string(LENGTH "${hex}" hexLength)
math(EXPR remainder "${hexLength} % 8")
if(hexLength EQUAL 0 OR NOT remainder EQUAL 0)
  message(FATAL_ERROR "${INPUT}: not a SPIR-V module (size is not a multiple of 4 bytes)")
endif()
# SPIR-V words are little-endian on disk: bytes b0 b1 b2 b3 form the word 0xb3b2b1b0.
string(REGEX REPLACE "(..)(..)(..)(..)" "0x\\4\\3\\2\\1u," words "${hex}")
string(REGEX REPLACE "((0x[0-9a-f]+u,){8})" "\\1\n    " words "${words}")
file(WRITE "${OUTPUT}.tmp"
  "// Generated from ${INPUT} by render/cmake/embed_spirv.cmake. Do not edit.\n"
  "inline constexpr uint32_t ${NAME}[] = {\n    ${words}\n};\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
