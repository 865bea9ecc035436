"""The instruction mix of a CUDA kernel's loops, from SASS (cuobjdump -sass output), grouped by pipe.

    python benchmarks/sass_mix.py FILE.sass [LO HI]

Prints, for the code between byte offsets LO and HI (default: the second-largest backward-branch span, the
flight kernel's substep loop inside the grid-stride loop), how many instructions of each opcode there are
(static counts: branches the loop skips are counted too), grouped into FP32 (FFMA/FADD/FMUL/FMNMX/FSETP/FSEL),
MUFU (special functions), integer/logic (IMAD/IADD3/LOP3/ISETP/SEL/SHF/...), conversions, memory, control.
Useful with benchmarks/sass_sm90.py: compile for sm_90 here, count, change, count again, before any device time.
"""

import collections
import re
import sys

GROUPS = {
    "fp32": ("FFMA", "FADD", "FMUL", "FMNMX", "FSETP", "FSEL", "FCHK", "FSET"),
    "mufu": ("MUFU",),
    "int/logic": ("IMAD", "IADD3", "LOP3", "ISETP", "SEL", "SHF", "LEA", "IABS", "IMNMX", "PLOP3", "P2R", "R2P",
                  "VIADD", "VIMNMX", "ISCADD", "FLO", "POPC", "PRMT", "SGXT", "BMSK", "IMUL", "HFMA2", "UISETP"),
    "convert": ("F2I", "I2F", "F2F", "FRND", "I2FP", "F2IP"),
    "memory": ("LDG", "STG", "LDL", "STL", "LDS", "STS", "LDC", "ULDC", "LD", "ST", "ATOM", "RED"),
    "move": ("MOV", "S2R", "CS2R", "S2UR", "UMOV", "R2UR"),
    "control": ("BRA", "BSSY", "BSYNC", "EXIT", "CALL", "RET", "WARPSYNC", "BAR", "NOP", "YIELD", "BREAK", "BPT"),
}


def parse(sass: str):
    return [(int(m.group(1), 16), m.group(2)) for m in
            re.finditer(r"/\*([0-9a-f]{4,})\*/\s+(?:@!?U?P\w+\s+)?([A-Z][A-Z0-9_]*)[.A-Z0-9_]*\s*[^;]*;", sass)]


def loop_span(sass: str, ins):
    spans = []
    for m in re.finditer(r"/\*([0-9a-f]{4,})\*/\s+(?:@!?U?P\w+\s+)?BRA[^;]*?0x([0-9a-f]+)", sass):
        a, t = int(m.group(1), 16), int(m.group(2), 16)
        if t < a:
            spans.append((t, a))
    spans.sort(key=lambda s: s[1] - s[0], reverse=True)
    return spans[1] if len(spans) > 1 else spans[0]


def main():
    sass = open(sys.argv[1]).read()
    ins = parse(sass)
    lo, hi = (int(sys.argv[2]), int(sys.argv[3])) if len(sys.argv) > 3 else loop_span(sass, ins)
    body = [op for a, op in ins if lo <= a <= hi]
    counts = collections.Counter(body)
    print(f"{len(body)} instructions in [{lo:#x}, {hi:#x}] ({len(ins)} in the file)")
    seen = set()
    for g, ops in GROUPS.items():
        n = sum(counts[o] for o in ops)
        seen |= set(ops)
        print(f"  {g:10s} {n:5d}  " + " ".join(f"{o}:{counts[o]}" for o in ops if counts[o]))
    rest = {o: c for o, c in counts.items() if o not in seen}
    print(f"  {'other':10s} {sum(rest.values()):5d}  " + " ".join(f"{o}:{c}" for o, c in sorted(rest.items())))


if __name__ == "__main__":
    main()
