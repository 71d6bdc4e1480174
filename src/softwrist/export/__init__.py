"""Export a controller design as a self-contained C99 library (``softwrist export``).

:func:`~softwrist.export.design.paper_design` reads the arrays of the Python design,
:func:`~softwrist.export.generate.write_library` writes the C library (its own QP solver,
``math.h`` its only dependency),
:func:`~softwrist.export.build.build_shared` compiles it for the host (cached) and
:class:`~softwrist.export.ctypes_controller.CController` runs it as a 2-D controller.
"""
