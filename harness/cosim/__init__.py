"""Co-simulation masters and interop: fmpy's ``FMU2Slave`` by name (:mod:`.fmu`), the
harness's own Gauss-Seidel/Jacobi master (:mod:`.master`), the closed loop in
libcosim/OSP (:mod:`.osp`) and as an SSP package in fmpy, libcosim and ecos
(:mod:`.ssp`), the FMUs' reference results (:mod:`.refresults`), the pinned golden
traces (:mod:`.golden`), and the step after the FMU build (:mod:`.postbuild`)."""
