"""A Python function on the host as a named XLA FFI custom call on the CPU, so that programs calling it
can be written to JAX's persistent compilation cache.

``jax.pure_callback`` refers to its function by an index into the executable's own list of Python
callables, and JAX never writes such an executable to its persistent cache (``_cache_write`` returns
early on host callbacks): every process compiles every program with a callback again, ≈ 12 CPU-s for
one push-trial rollout of the MuJoCo C engine. A call through :func:`call` is the same custom call in
the program (the same operands, results and vmap rule), addressed by a name instead, which any process
can resolve once it has registered that name with :func:`register`. The program around it is the same
HLO, so it compiles to the same code.

The handler is a ``ctypes`` function implementing XLA's FFI C ABI (``xla/ffi/api/c_api.h``, the struct
layouts below): it answers XLA's metadata query, views the operands and results as numpy arrays (no
copy), calls the registered function and copies what it returns into the results. An exception in the
function becomes an XLA error (the program raises it), never a silently unwritten result.

XLA may run such a program asynchronously, after the call that dispatched it has returned. A process that
exits with one still running would hang: the handler waits for the interpreter lock that the exiting
interpreter holds while it waits for XLA's threads. So the first :func:`register` adds an exit hook that
waits for every live array (the outputs of any program still running) first.
"""
from __future__ import annotations

import atexit
import ctypes as C
import threading
import traceback

import jax
import numpy as np

#: XLA_FFI_DataType -> numpy dtype (the types a registered function may take or return)
_DTYPES = {1: np.bool_, 2: np.int8, 3: np.int16, 4: np.int32, 5: np.int64, 6: np.uint8, 7: np.uint16,
           8: np.uint32, 9: np.uint64, 11: np.float32, 12: np.float64}
_METADATA_EXTENSION = 1  # XLA_FFI_Extension_Metadata
_EXECUTE = 3  # XLA_FFI_ExecutionStage_EXECUTE
_INTERNAL = 13  # XLA_FFI_Error_Code_INTERNAL
#: the FFI version the handler reports to XLA's metadata query; jaxlib 0.10.2 (which ships the 0.3 header)
#: accepts it, and the handler reads only the call frame's fields up to its attributes
_API_VERSION = (0, 1)


class _ExtBase(C.Structure):
    pass


_ExtBase._fields_ = [("struct_size", C.c_size_t), ("type", C.c_int), ("next", C.POINTER(_ExtBase))]


class _ApiVersion(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("major", C.c_int),
                ("minor", C.c_int)]


class _Metadata(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("api_version", _ApiVersion), ("traits", C.c_uint32),
                ("state_type_id", C.c_int64)]


class _MetadataExt(C.Structure):
    _fields_ = [("extension_base", _ExtBase), ("metadata", C.POINTER(_Metadata))]


class _Buffer(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("dtype", C.c_int),
                ("data", C.c_void_p), ("rank", C.c_int64), ("dims", C.POINTER(C.c_int64))]


class _List(C.Structure):  # XLA_FFI_Args and XLA_FFI_Rets
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("size", C.c_int64),
                ("types", C.POINTER(C.c_int)), ("items", C.POINTER(C.c_void_p))]


class _Attrs(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("size", C.c_int64),
                ("types", C.POINTER(C.c_int)), ("names", C.c_void_p), ("items", C.POINTER(C.c_void_p))]


class _CallFrame(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.POINTER(_ExtBase)), ("api", C.c_void_p),
                ("ctx", C.c_void_p), ("stage", C.c_int), ("args", _List), ("rets", _List), ("attrs", _Attrs),
                ("future", C.c_void_p)]


class _ErrorCreateArgs(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("message", C.c_char_p),
                ("errc", C.c_int)]


_ERROR_CREATE = C.CFUNCTYPE(C.c_void_p, C.POINTER(_ErrorCreateArgs))


class _ApiHead(C.Structure):  # the first fields of XLA_FFI_Api
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("api_version", _ApiVersion),
                ("internal_api", C.c_void_p), ("error_create", _ERROR_CREATE)]


_HANDLER = C.CFUNCTYPE(C.c_void_p, C.POINTER(_CallFrame))
#: name -> (the function, its ctypes handler: kept alive as long as XLA may call it)
_TARGETS: dict = {}
_LOCK = threading.Lock()


def _array(ptr) -> np.ndarray:
    """A numpy view of one XLA_FFI_Buffer."""
    b = C.cast(ptr, C.POINTER(_Buffer)).contents
    shape = tuple(b.dims[i] for i in range(b.rank))
    dtype = np.dtype(_DTYPES[b.dtype])
    nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if nbytes == 0:
        return np.zeros(shape, dtype)
    return np.frombuffer((C.c_char * nbytes).from_address(b.data), dtype).reshape(shape)


def _error(frame, message: str):
    api = C.cast(frame.api, C.POINTER(_ApiHead)).contents
    text = message.encode("utf-8", "replace")
    args = _ErrorCreateArgs(C.sizeof(_ErrorCreateArgs), None, text, _INTERNAL)
    return api.error_create(C.byref(args))


def _run(name: str, frame) -> None:
    fn = _TARGETS[name][0]
    args = [_array(frame.args.items[i]) for i in range(frame.args.size)]
    for a in args:
        a.flags.writeable = False
    rets = [_array(frame.rets.items[i]) for i in range(frame.rets.size)]
    outs = fn(*args)
    if len(outs) != len(rets):
        raise ValueError(f"{name} returned {len(outs)} arrays for {len(rets)} results")
    for i, (r, o) in enumerate(zip(rets, outs)):
        o = np.asarray(o)
        if o.shape != r.shape or o.dtype != r.dtype:
            raise ValueError(f"{name} result {i}: {o.dtype}{list(o.shape)} where the program expects "
                             f"{r.dtype}{list(r.shape)}")
        np.copyto(r, o)


def _handler_for(name: str):
    def handler(frame_ptr):
        frame = frame_ptr.contents
        ext = frame.extension_start
        if ext and ext.contents.type == _METADATA_EXTENSION:  # XLA asks which FFI version this speaks
            meta = C.cast(ext, C.POINTER(_MetadataExt)).contents.metadata.contents
            meta.api_version.major, meta.api_version.minor = _API_VERSION
            meta.traits = 0
            return None
        if frame.stage != _EXECUTE:
            return None
        try:
            _run(name, frame)
        except BaseException as e:  # noqa: BLE001 - any error must reach XLA, or the results stay unwritten
            return _error(frame, f"host call {name} failed: {type(e).__name__}: {e}\n{traceback.format_exc()}")
        return None
    return _HANDLER(handler)


def _finish_running_programs() -> None:
    jax.block_until_ready(jax.live_arrays())


def register(name: str, fn) -> None:
    """Make ``fn(*arrays) -> sequence of arrays`` the CPU custom call ``name`` of :func:`call`. Registering
    a name again replaces its function (XLA keeps the first handler, which looks the function up by name
    at each call)."""
    with _LOCK:
        if not _TARGETS:
            atexit.register(_finish_running_programs)  # after jax's own hooks, so it runs before them
        if name in _TARGETS:
            _TARGETS[name] = (fn, _TARGETS[name][1])
            return
        handler = _handler_for(name)
        _TARGETS[name] = (fn, handler)
        jax.ffi.register_ffi_target(name, jax.ffi.pycapsule(handler), platform="cpu")


def call(name: str, result_shapes, *args, vmap_method: str = "expand_dims"):
    """``jax.pure_callback(fn, result_shapes, *args, vmap_method=...)`` for the function registered as
    ``name``: a tuple of arrays of ``result_shapes`` (a sequence of ``jax.ShapeDtypeStruct``)."""
    if name not in _TARGETS:
        raise KeyError(f"no host function registered as {name!r} (host_call.register)")
    return tuple(jax.ffi.ffi_call(name, tuple(result_shapes), vmap_method=vmap_method)(*args))
