"""__init__ templates of the shapes the package's dataclasses have, compiled ahead: its
bytecode loads in a fraction of compiling them at every start. Written by `python
bench/records_shapes.py` (tests/test_records_dataclass.py checks it is current); do not edit."""

def _dc_outer_0(__dataclass_builtins_object__, _dc_d0, _dc_d1, _dc_d2, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2): self._dc_n0 = _dc_d0() if _dc_a0 is _dc_factory else _dc_a0; self._dc_n1 = _dc_d1() if _dc_a1 is _dc_factory else _dc_a1; self._dc_n2 = _dc_d2() if _dc_a2 is _dc_factory else _dc_a2
    return __init__

def _dc_outer_1(__dataclass_builtins_object__, _dc_d0, _dc_d1, _dc_d2, _dc_d3, _dc_d4, _dc_d5, _dc_d6, _dc_d7, _dc_d8, _dc_d9, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10): self._dc_n0 = _dc_d0() if _dc_a0 is _dc_factory else _dc_a0; self._dc_n1 = _dc_d1() if _dc_a1 is _dc_factory else _dc_a1; self._dc_n2 = _dc_d2() if _dc_a2 is _dc_factory else _dc_a2; self._dc_n3 = _dc_d3() if _dc_a3 is _dc_factory else _dc_a3; self._dc_n4 = _dc_d4() if _dc_a4 is _dc_factory else _dc_a4; self._dc_n5 = _dc_d5() if _dc_a5 is _dc_factory else _dc_a5; self._dc_n6 = _dc_d6() if _dc_a6 is _dc_factory else _dc_a6; self._dc_n7 = _dc_d7() if _dc_a7 is _dc_factory else _dc_a7; self._dc_n8 = _dc_d8() if _dc_a8 is _dc_factory else _dc_a8; self._dc_n9 = _dc_d9() if _dc_a9 is _dc_factory else _dc_a9; self._dc_n10 = _dc_a10
    return __init__

def _dc_outer_2(__dataclass_builtins_object__, _dc_d1, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_d1() if _dc_a1 is _dc_factory else _dc_a1
    return __init__

def _dc_outer_3(__dataclass_builtins_object__, _dc_d1, _dc_d2, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_d1() if _dc_a1 is _dc_factory else _dc_a1; self._dc_n2 = _dc_d2() if _dc_a2 is _dc_factory else _dc_a2
    return __init__

def _dc_outer_4(__dataclass_builtins_object__, _dc_d1, _dc_d2, _dc_d3, _dc_d5, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_d1() if _dc_a1 is _dc_factory else _dc_a1; self._dc_n2 = _dc_d2() if _dc_a2 is _dc_factory else _dc_a2; self._dc_n3 = _dc_d3() if _dc_a3 is _dc_factory else _dc_a3; self._dc_n4 = _dc_a4; self._dc_n5 = _dc_d5() if _dc_a5 is _dc_factory else _dc_a5; self._dc_n6 = _dc_a6
    return __init__

def _dc_outer_5(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_a1; self._dc_n2 = _dc_a2
    return __init__

def _dc_outer_6(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_a1; self._dc_n2 = _dc_a2; self._dc_n3 = _dc_a3
    return __init__

def _dc_outer_7(__dataclass_builtins_object__, _dc_d4, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_a1; self._dc_n2 = _dc_a2; self._dc_n3 = _dc_a3; self._dc_n4 = _dc_d4() if _dc_a4 is _dc_factory else _dc_a4; self._dc_n5 = _dc_a5; self._dc_n6 = _dc_a6; self._dc_n7 = _dc_a7; self._dc_n8 = _dc_a8
    return __init__

def _dc_outer_8(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_a1; self._dc_n2 = _dc_a2; self._dc_n3 = _dc_a3; self._dc_n4 = _dc_a4
    return __init__

def _dc_outer_9(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_a1; self._dc_n2 = _dc_a2; self._dc_n3 = _dc_a3; self._dc_n4 = _dc_a4; self._dc_n5 = _dc_a5; self._dc_n6 = _dc_a6
    return __init__

def _dc_outer_10(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_a1; self._dc_n2 = _dc_a2; self._dc_n3 = _dc_a3; self._dc_n4 = _dc_a4; self._dc_n5 = _dc_a5; self._dc_n6 = _dc_a6; self._dc_n7 = _dc_a7
    return __init__

def _dc_outer_11(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10): self._dc_n0 = _dc_a0; self._dc_n1 = _dc_a1; self._dc_n2 = _dc_a2; self._dc_n3 = _dc_a3; self._dc_n4 = _dc_a4; self._dc_n5 = _dc_a5; self._dc_n6 = _dc_a6; self._dc_n7 = _dc_a7; self._dc_n8 = _dc_a8; self._dc_n9 = _dc_a9; self._dc_n10 = _dc_a10
    return __init__

def _dc_outer_12(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0)
    return __init__

def _dc_outer_13(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1)
    return __init__

def _dc_outer_14(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2)
    return __init__

def _dc_outer_15(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3)
    return __init__

def _dc_outer_16(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); self.__post_init__()
    return __init__

def _dc_outer_17(__dataclass_builtins_object__, _dc_d4, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_d4() if _dc_a4 is _dc_factory else _dc_a4)
    return __init__

def _dc_outer_18(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4)
    return __init__

def _dc_outer_19(__dataclass_builtins_object__, _dc_d5, _dc_d6, _dc_d7, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_d5() if _dc_a5 is _dc_factory else _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_d6() if _dc_a6 is _dc_factory else _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_d7() if _dc_a7 is _dc_factory else _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8)
    return __init__

def _dc_outer_20(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5)
    return __init__

def _dc_outer_21(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6)
    return __init__

def _dc_outer_22(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); self.__post_init__()
    return __init__

def _dc_outer_23(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7)
    return __init__

def _dc_outer_24(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8)
    return __init__

def _dc_outer_25(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9)
    return __init__

def _dc_outer_26(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9); __dataclass_builtins_object__.__setattr__(self, '_dc_n10', _dc_a10)
    return __init__

def _dc_outer_27(__dataclass_builtins_object__, _dc_d11, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10, _dc_a11): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9); __dataclass_builtins_object__.__setattr__(self, '_dc_n10', _dc_a10); __dataclass_builtins_object__.__setattr__(self, '_dc_n11', _dc_d11() if _dc_a11 is _dc_factory else _dc_a11)
    return __init__

def _dc_outer_28(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10, _dc_a11): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9); __dataclass_builtins_object__.__setattr__(self, '_dc_n10', _dc_a10); __dataclass_builtins_object__.__setattr__(self, '_dc_n11', _dc_a11)
    return __init__

def _dc_outer_29(__dataclass_builtins_object__, _dc_d13, _dc_d14, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10, _dc_a11, _dc_a12, _dc_a13, _dc_a14, _dc_a15): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9); __dataclass_builtins_object__.__setattr__(self, '_dc_n10', _dc_a10); __dataclass_builtins_object__.__setattr__(self, '_dc_n11', _dc_a11); __dataclass_builtins_object__.__setattr__(self, '_dc_n12', _dc_a12); __dataclass_builtins_object__.__setattr__(self, '_dc_n13', _dc_d13() if _dc_a13 is _dc_factory else _dc_a13); __dataclass_builtins_object__.__setattr__(self, '_dc_n14', _dc_d14() if _dc_a14 is _dc_factory else _dc_a14); __dataclass_builtins_object__.__setattr__(self, '_dc_n15', _dc_a15)
    return __init__

def _dc_outer_30(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10, _dc_a11, _dc_a12, _dc_a13): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9); __dataclass_builtins_object__.__setattr__(self, '_dc_n10', _dc_a10); __dataclass_builtins_object__.__setattr__(self, '_dc_n11', _dc_a11); __dataclass_builtins_object__.__setattr__(self, '_dc_n12', _dc_a12); __dataclass_builtins_object__.__setattr__(self, '_dc_n13', _dc_a13)
    return __init__

def _dc_outer_31(__dataclass_builtins_object__, _dc_d14, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10, _dc_a11, _dc_a12, _dc_a13, _dc_a14, _dc_a15, _dc_a16, _dc_a17, _dc_a18, _dc_a19, _dc_a20): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9); __dataclass_builtins_object__.__setattr__(self, '_dc_n10', _dc_a10); __dataclass_builtins_object__.__setattr__(self, '_dc_n11', _dc_a11); __dataclass_builtins_object__.__setattr__(self, '_dc_n12', _dc_a12); __dataclass_builtins_object__.__setattr__(self, '_dc_n13', _dc_a13); __dataclass_builtins_object__.__setattr__(self, '_dc_n14', _dc_d14() if _dc_a14 is _dc_factory else _dc_a14); __dataclass_builtins_object__.__setattr__(self, '_dc_n15', _dc_a15); __dataclass_builtins_object__.__setattr__(self, '_dc_n16', _dc_a16); __dataclass_builtins_object__.__setattr__(self, '_dc_n17', _dc_a17); __dataclass_builtins_object__.__setattr__(self, '_dc_n18', _dc_a18); __dataclass_builtins_object__.__setattr__(self, '_dc_n19', _dc_a19); __dataclass_builtins_object__.__setattr__(self, '_dc_n20', _dc_a20)
    return __init__

def _dc_outer_32(__dataclass_builtins_object__, _dc_factory):
    def __init__(self, _dc_a0, _dc_a1, _dc_a2, _dc_a3, _dc_a4, _dc_a5, _dc_a6, _dc_a7, _dc_a8, _dc_a9, _dc_a10, _dc_a11, _dc_a12, _dc_a13, _dc_a14): __dataclass_builtins_object__.__setattr__(self, '_dc_n0', _dc_a0); __dataclass_builtins_object__.__setattr__(self, '_dc_n1', _dc_a1); __dataclass_builtins_object__.__setattr__(self, '_dc_n2', _dc_a2); __dataclass_builtins_object__.__setattr__(self, '_dc_n3', _dc_a3); __dataclass_builtins_object__.__setattr__(self, '_dc_n4', _dc_a4); __dataclass_builtins_object__.__setattr__(self, '_dc_n5', _dc_a5); __dataclass_builtins_object__.__setattr__(self, '_dc_n6', _dc_a6); __dataclass_builtins_object__.__setattr__(self, '_dc_n7', _dc_a7); __dataclass_builtins_object__.__setattr__(self, '_dc_n8', _dc_a8); __dataclass_builtins_object__.__setattr__(self, '_dc_n9', _dc_a9); __dataclass_builtins_object__.__setattr__(self, '_dc_n10', _dc_a10); __dataclass_builtins_object__.__setattr__(self, '_dc_n11', _dc_a11); __dataclass_builtins_object__.__setattr__(self, '_dc_n12', _dc_a12); __dataclass_builtins_object__.__setattr__(self, '_dc_n13', _dc_a13); __dataclass_builtins_object__.__setattr__(self, '_dc_n14', _dc_a14)
    return __init__

OUTERS = {
    (False, ('f', 'f', 'f'), False): _dc_outer_0,
    (False, ('f', 'f', 'f', 'f', 'f', 'f', 'f', 'f', 'f', 'f', 'v'), False): _dc_outer_1,
    (False, ('v', 'f'), False): _dc_outer_2,
    (False, ('v', 'f', 'f'), False): _dc_outer_3,
    (False, ('v', 'f', 'f', 'f', 'v', 'f', 'v'), False): _dc_outer_4,
    (False, ('v', 'v', 'v'), False): _dc_outer_5,
    (False, ('v', 'v', 'v', 'v'), False): _dc_outer_6,
    (False, ('v', 'v', 'v', 'v', 'f', 'v', 'v', 'v', 'v'), False): _dc_outer_7,
    (False, ('v', 'v', 'v', 'v', 'v'), False): _dc_outer_8,
    (False, ('v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_9,
    (False, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_10,
    (False, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_11,
    (True, ('v',), False): _dc_outer_12,
    (True, ('v', 'v'), False): _dc_outer_13,
    (True, ('v', 'v', 'v'), False): _dc_outer_14,
    (True, ('v', 'v', 'v', 'v'), False): _dc_outer_15,
    (True, ('v', 'v', 'v', 'v'), True): _dc_outer_16,
    (True, ('v', 'v', 'v', 'v', 'f'), False): _dc_outer_17,
    (True, ('v', 'v', 'v', 'v', 'v'), False): _dc_outer_18,
    (True, ('v', 'v', 'v', 'v', 'v', 'f', 'f', 'f', 'v'), False): _dc_outer_19,
    (True, ('v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_20,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_21,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v'), True): _dc_outer_22,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_23,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_24,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_25,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_26,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'f'), False): _dc_outer_27,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_28,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'f', 'f', 'v'), False): _dc_outer_29,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_30,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'f', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_31,
    (True, ('v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v', 'v'), False): _dc_outer_32,
}
