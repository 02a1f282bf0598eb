# Writes the file IN into OUT as a C++ string constant direx::kDefaultSpecText.
file(READ ${IN} text)
file(WRITE ${OUT} "namespace direx {\nextern const char* const kDefaultSpecText;\n"
                  "const char* const kDefaultSpecText = R\"direx_pbtxt(${text})direx_pbtxt\";\n}\n")
