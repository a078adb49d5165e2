"""Array steps written once for NumPy (the host loop) and JAX (the device-resident loop):
each takes either kind and answers in the same kind (``__array_namespace__``); and the padded
sizes that keep jitted shapes few."""


def row_scatter(width: int, columns, values, fill=0):
    """[S, width] filled with ``fill``, then out[s, columns[s, k]] = values[s, k] (values
    broadcast against columns [S, K]); a column of ``width`` or more writes nothing. Within a
    row the other columns must not repeat (which write would win is not defined in JAX)."""
    xp = columns.__array_namespace__()
    streams = xp.arange(columns.shape[0])[:, None]
    values = xp.broadcast_to(xp.asarray(values), columns.shape)
    out = xp.full((columns.shape[0], width + 1), fill, dtype=values.dtype)   # +1: the spare
    columns = xp.minimum(columns, width)
    if hasattr(out, "at"):
        out = out.at[streams, columns].set(values)
    else:
        out[streams, columns] = values
    return out[:, :width]


def padded_size(n: int, minimum: int = 1) -> int:
    """Smallest power of two >= n (and >= minimum): padded sizes that rarely recompile."""
    return max(minimum, 1 << max(int(n) - 1, 0).bit_length())
