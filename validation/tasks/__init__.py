"""Independent tasks (e.g. one FEM transient), an on-disk result cache, executors: ``task``
(the task, its key and result check), ``cache`` (the verified cache), ``executors`` (process
pool, Dask), ``fem`` and ``rom`` (the task functions).

A :class:`Task` names a top-level function (``"package.module:function"``) and its
JSON-serialisable keyword inputs. Its key hashes the function name, the inputs and the
code version (all of gyroval's sources and the exudyn/numpy/scipy versions), so changed code
never reuses a stale result. Results are JSON files written atomically (temporary file +
``os.replace``) as each task finishes: a run killed at any moment (even SIGKILL) keeps
every finished task, and a restart runs only the missing ones.

Every cache entry carries its key, function, inputs and code version and is verified when
read (docs/validation.md, "Task cache"): the key recomputed from the stored function, inputs
and code version must equal the file's name and the requested task's key, and the result
must pass its function's :class:`ResultSpec` (finite numbers; null only where declared). An
entry that fails is recomputed, and one line on stderr names the file and the reason.
Transient failures (MemoryError, a worker process that died) are never cached.

Executors: a local process pool (default; workers exit when the main process dies) or, for
clusters, any ``concurrent.futures.Executor`` such as a Dask client's (:func:`dask_executor`).
"""
