"""Per-knot CasADi functions mapped over the mesh, compiled to C and cached (``docs/DESIGN.md`` §4.3)."""
