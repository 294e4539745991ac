"""fleet: distributed FCS-MPC formation collision avoidance for unmanned surface vehicles."""

import os

# numpy chooses some float64 loops by the CPU it finds: with AVX-512 (numpy's X86_V4 group) its
# sin, cos, exp and log come from SVML and round differently from the C library's, so the same
# scenario would give other bytes there than on a machine without AVX-512 (the golden hashes of
# tests/golden differed on two machines; on one, numpy's X86_V2 and X86_V3 paths gave the same
# bytes). Every fleet process turns those loops off before numpy loads, so that the numbers do
# not depend on which x86-64 machine runs them (docs/architecture.md, "Reproducible numbers").
# A setting already in the environment wins.
os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR")

__version__ = "0.1.0"
