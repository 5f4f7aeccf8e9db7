"""One way to call a compiled kernel from Python: its compiled code for the types of the
arguments the caller always passes.

A Python object with a kernel (``Plant``, ``RcacController``, ``PidController``) holds the
kernel's arrays as one NamedTuple (``kernel_arrays``, the same arrays the offline engine's loop
is given) and calls the kernel on it once a sample. Through numba's dispatcher every call
types its arguments again, in Python for a NamedTuple: 2 to 4 us for the plant's or RCAC's
arrays, as much as the step itself. :func:`compiled_for` types them once: it compiles the
kernel for those types, or loads it from numba's cache (``cache=True`` kernels, once per
process), and returns the compiled code's entry point, which only unboxes the arguments (about
40 ns per array, 10 ns per scalar).

The entry point does not check its arguments: call it with arguments of the types it was
made for, i.e. the object's own ``kernel_arrays`` and Python floats, and make it again when
the arrays are replaced (``reset``).

Building an object compiles nothing (:func:`on_first_call`): the first call does, so that a
node compiles inside the start-up stretch a stop signal abandons
(``nodes/node_main.compile_kernels``), and a process that never steps loads no kernel (nor
what numba's first load imports, scipy.linalg among it).
"""

from __future__ import annotations

from numba import typeof


def compiled_for(kernel, *arguments):
    """The compiled entry point of the njit function ``kernel`` for the types of
    ``arguments`` (compiled, or loaded from numba's cache, the first time)."""
    return kernel.compile(tuple(typeof(argument) for argument in arguments))


def on_first_call(owner, name: str, kernel, *arguments) -> None:
    """Set ``owner.<name>`` to a stand-in that, when first called, puts
    ``compiled_for(kernel, *arguments)`` in its own place and calls it: the entry point is
    typed by ``arguments`` (the types every call passes), not by the first call's."""

    def first_call(*call_arguments):
        entry = compiled_for(kernel, *arguments)
        setattr(owner, name, entry)
        return entry(*call_arguments)

    setattr(owner, name, first_call)
