"""Tables of entities: one kind of body, its columns kept in step by construction.

A :class:`Table` holds columns of one length (``count``), each an array named with the
entity's prefix (``lump_id``, ``lump_volume``...). Rows are only appended and removed through
the table, so no column can fall out of step with the others; ``remove(mask)`` drops rows from
every column at once. A table may own *members*: a ragged block of rows per entity (the
particles of a body), counted by one of its columns, removed with their entity.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Table"]


class Table:
    """Columns of one entity kind.

    columns: name -> (shape of one row, dtype). members: (name, row shape, count column) or
    None: a ragged array ``name`` (M, *row shape) with ``count column`` rows per entity, in
    entity order. Columns are read as attributes (``table.lump_id``); ``version`` changes
    whenever rows come or go, so derived indices can be cached against it.
    """

    def __init__(self, columns: dict[str, tuple[tuple, type]], members: tuple[str, tuple, str] | None = None):
        self._columns = dict(columns)
        self._members = members
        for name, (shape, dtype) in self._columns.items():
            setattr(self, name, np.zeros((0,) + tuple(shape), dtype=dtype))
        if members is not None:
            setattr(self, members[0], np.zeros((0,) + tuple(members[1])))
        self.version = 0

    @property
    def count(self) -> int:
        return len(getattr(self, next(iter(self._columns))))

    def __len__(self) -> int:
        return self.count

    @property
    def names(self) -> tuple[str, ...]:
        """Every array of the table: its columns, then its members."""
        return tuple(self._columns) + ((self._members[0],) if self._members else ())

    def append(self, rows: int = 1, members=None, **values) -> None:
        """Append ``rows`` rows; ``values`` gives every column (a row, or ``rows`` rows), and
        ``members`` the new entities' member rows (when the table has members)."""
        missing = set(self._columns) - set(values)
        if missing or set(values) - set(self._columns):
            raise KeyError(f"append needs exactly the columns {sorted(self._columns)}, got {sorted(values)}")
        for name, (shape, dtype) in self._columns.items():
            new = np.asarray(values[name], dtype=dtype).reshape((rows,) + tuple(shape))
            setattr(self, name, np.concatenate([getattr(self, name), new]))
        if self._members is not None:
            name, shape, _ = self._members
            setattr(self, name, np.concatenate([getattr(self, name), np.asarray(members).reshape((-1,) + shape)]))
        self.version += 1

    def remove(self, mask) -> None:
        """Drop the rows where ``mask`` (count,) is True, from every column and the members."""
        mask = np.asarray(mask, dtype=bool)
        if not mask.any():
            return
        keep = ~mask
        if self._members is not None:
            name, _, counted_by = self._members
            setattr(self, name, getattr(self, name)[np.repeat(keep, getattr(self, counted_by))])
        for name in self._columns:
            setattr(self, name, getattr(self, name)[keep])
        self.version += 1

    def member_start(self) -> np.ndarray:
        """(count + 1,) the first member row of each entity."""
        start = np.zeros(self.count + 1, dtype=np.int64)
        np.cumsum(getattr(self, self._members[2]), out=start[1:])
        return start

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column and the members, by name (copies): for state files."""
        return {name: getattr(self, name).copy() for name in self.names}

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """Replace the table's contents with ``arrays`` (as :meth:`arrays` gives them)."""
        for name, (shape, dtype) in self._columns.items():
            setattr(self, name, np.asarray(arrays[name], dtype=dtype).reshape((-1,) + tuple(shape)))
        if self._members is not None:
            name, shape, _ = self._members
            setattr(self, name, np.asarray(arrays[name], dtype=np.float64).reshape((-1,) + tuple(shape)))
        self.version += 1
