# The compiler's types for assign.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): a C loop of dictionary
# insertions; the values indexed as an exact tuple (a NamedTuple would take the generic, slower item lookup).

import cython

@cython.locals(items=tuple, i=cython.Py_ssize_t)
cpdef assign(dict target, names, values)
