#!/bin/sh
# tests/check_kernel_isolation.sh OBJDUMP BINARY — fails when a function of BINARY outside the
# dispatched kernel namespaces (topocoords::detail::avx2_fma, ::avx512, and the test's own
# lanes_avx2_fma / lanes_avx512) contains a VEX- or EVEX-encoded instruction, or when no function
# inside them does. The compiler's intrinsics (_mm*, _k*: static functions of <immintrin.h> with
# their own target attributes, emitted out of line by unoptimised builds) are not counted. Registered by tests/CMakeLists.txt for x86-64 builds whose flags do not
# enable AVX themselves (the release preset): there, any such instruction elsewhere would be an
# inline function compiled under a target pragma (detail/writhe_dispatch.hpp) that the linker
# may keep for callers on a CPU without AVX.
set -eu
objdump=$1
binary=$2
listing=$("$objdump" -d -C --no-show-raw-insn "$binary" |
  awk '/^[0-9a-f]+ <.*>:$/ { fn = $0 } /^ +[0-9a-f]+:[ \t]+v[a-z]/ { print fn }' | sort -u |
  grep -v -E '^[0-9a-f]+ <_(mm[0-9]*|k[a-z])' || true)
inside=$(printf '%s\n' "$listing" | grep -c -E 'avx2_fma::|avx512::|lanes_avx' || true)
outside=$(printf '%s\n' "$listing" | grep -v -E 'avx2_fma::|avx512::|lanes_avx' | grep -c . || true)
echo "functions with AVX instructions: $inside in the dispatched namespaces, $outside elsewhere"
if [ "$outside" -ne 0 ]; then
  printf '%s\n' "$listing" | grep -v -E 'avx2_fma::|avx512::|lanes_avx' | head -20
  exit 1
fi
[ "$inside" -gt 0 ]
