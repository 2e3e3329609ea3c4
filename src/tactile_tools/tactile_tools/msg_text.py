"""Text forms of ROS messages for ``tactile inspect echo`` (no rclpy import; messages duck-typed).

:func:`to_text` prints every field, nested messages indented, like ``ros2 topic echo``; arrays
longer than ``max_items`` are cut (``--truncate``) or hidden (``--no-arr``). :func:`summarize` is
the one-line form of the tactile message types (``--summary``).
"""

from __future__ import annotations

import array
import math

import numpy as np


def _stamp(header) -> str:
    return f'{int(header.stamp.sec)}.{int(header.stamp.nanosec):09d}'


def _is_message(value) -> bool:
    return hasattr(value, 'get_fields_and_field_types')


def _scalar(value) -> str:
    if isinstance(value, bytes) and len(value) == 1:       # rosidl 'byte'/'char' fields
        return str(value[0])
    if isinstance(value, str):
        return repr(value) if value == '' or value.strip() != value or ':' in value else value
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _sequence(values, type_name: str, max_items: int | None, no_arr: bool) -> str:
    n = len(values)
    if no_arr:
        return f"'<sequence type: {type_name}, length: {n}>'"
    items = values if max_items is None or n <= max_items else values[:max_items]
    text = ', '.join(_scalar(v) for v in (items.tolist() if isinstance(items,
                                                                       np.ndarray) else items))
    if max_items is not None and n > max_items:
        return f'[{text}, ...]  # {n} items, first {max_items} shown'
    return f'[{text}]'


def to_text(msg, *, max_items: int | None = 16, no_arr: bool = False, indent: int = 0) -> str:
    """YAML-like listing of every field of ``msg`` (nested messages indented two spaces).

    Sequences of numbers longer than ``max_items`` show their first ``max_items`` and the count
    (``None`` = full length); ``no_arr`` replaces every array by its type and length.
    """
    pad = ' ' * indent
    lines = []
    for name, type_name in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if _is_message(value):
            lines.append(f'{pad}{name}:')
            lines.append(to_text(value, max_items=max_items, no_arr=no_arr, indent=indent + 2))
        elif isinstance(value, (list, tuple, array.array, np.ndarray, bytes)) and not (
                isinstance(value, bytes) and len(value) == 1):
            seq = list(value) if isinstance(value, bytes) else value
            if len(seq) and _is_message(seq[0]):
                if no_arr:
                    lines.append(f"{pad}{name}: '<sequence type: {type_name}, length: {len(seq)}>'")
                    continue
                lines.append(f'{pad}{name}:')
                shown = seq if max_items is None else seq[:max_items]
                for item in shown:
                    body = to_text(item, max_items=max_items, no_arr=no_arr, indent=indent + 4)
                    lines.append(f'{pad}  - ' + body.lstrip(' '))
                if len(shown) < len(seq):
                    lines.append(f'{pad}  # {len(seq)} items, first {len(shown)} shown')
            else:
                lines.append(f'{pad}{name}: {_sequence(seq, type_name, max_items, no_arr)}')
        else:
            lines.append(f'{pad}{name}: {_scalar(value)}')
    return '\n'.join(lines) if lines else f'{pad}{{}}'


def summarize(msg) -> str:
    """One human-readable line for a message (tactile types in detail, others abbreviated)."""
    name = type(msg).__name__
    if name == 'Image':
        text = (f'stamp={_stamp(msg.header)} frame_id={msg.header.frame_id} '
                f'encoding={msg.encoding} shape={msg.height}x{msg.width}')
        if msg.encoding == '32FC1' and len(msg.data) == 4 * msg.height * msg.width:
            a = np.frombuffer(msg.data, dtype='<f4')
            if a.size:
                text += f' min={a.min():.6g} max={a.max():.6g} sum={a.sum(dtype=np.float64):.6g}'
        return text
    if name == 'Header':
        return f'stamp={_stamp(msg)} class={msg.frame_id}'
    if name == 'String':
        return msg.data
    if name == 'PoseStamped':
        p, q = msg.pose.position, msg.pose.orientation
        yaw = math.degrees(2.0 * math.atan2(q.z, q.w))
        return (f'stamp={_stamp(msg.header)} frame_id={msg.header.frame_id} '
                f'x={p.x * 1e3:.3f}mm y={p.y * 1e3:.3f}mm yaw={yaw:.2f}deg')
    if name == 'DiagnosticArray':
        parts = []
        for st in msg.status:
            level = st.level if isinstance(st.level, int) else int.from_bytes(st.level, 'little')
            kv = ' '.join(f'{v.key}={v.value}' for v in st.values)
            parts.append(f'{st.name} [{level}] {st.message} {kv}'.rstrip())
        return f'stamp={_stamp(msg.header)} ' + ' | '.join(parts)
    text = repr(msg)
    return text if len(text) <= 200 else text[:197] + '...'
