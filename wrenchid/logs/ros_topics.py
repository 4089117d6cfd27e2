"""From the messages of ROS topics to a :class:`~wrenchid.recording.Recording`.

The MCAP and bag readers find the topics and the message bytes; this module does the rest, the
same way for every ROS format:

1. :meth:`RosAssembler.add_topic` plans each topic: the stream rules of its type
   (:mod:`wrenchid.logs.ros_messages`) that the caller wants, the ``topics`` overrides naming
   it, the header stamp; it checks the override field paths against the message definition.
2. The reader feeds message bytes in batches (:meth:`~TopicPlan.add_cdr`,
   :meth:`~TopicPlan.add_ros1`, :meth:`~TopicPlan.add_json`) and the log time of every message
   (:meth:`~TopicPlan.add_log_times`); batches are decoded in bulk as they come
   (:class:`~wrenchid.logs.wire.cdr.BulkDecoder`), so only the decoded columns are kept.
3. :meth:`RosAssembler.finish` chooses stamps per topic, resolves which topic gives each stream
   (overrides first, then priorities; ties are ambiguous), converts, and builds the Series with
   :func:`~wrenchid.recording.finalize_series`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.logs.column_store import ColumnStore
from wrenchid.logs.ros_messages import (
    StampKind,
    StreamRule,
    choose_stamps,
    converts,
    elements_rule,
    expected_width,
    field_rule,
    rules_for,
    stamp_fields,
    stamps_from_columns,
)
from wrenchid.logs.wire.cdr import BulkDecoder, Wire
from wrenchid.logs.wire.msgdef import MsgRegistry
from wrenchid.logs.wire.selectors import (
    Resolved,
    Selector,
    extract,
    fixed_width,
    resolve_selector,
)
from wrenchid.recording import (
    CANONICAL_STREAMS,
    Issue,
    ReadOptions,
    Recording,
    Series,
    Source,
    TopicInfo,
    TopicSpec,
    finalize_series,
)

__all__ = ["RosAssembler", "TopicPlan"]

IntArray = NDArray[np.int64]


@dataclass
class _Use:
    """One way a topic may give a stream: a rule, and for overrides the spec."""

    rule: StreamRule
    sel_index: tuple[int, ...]
    spec: TopicSpec | None = None


class TopicPlan:
    """What to decode from one topic, and what was decoded so far.

    Attributes:
        topic: topic name.
        msgtype: message type as the log names it.
        encoding: ``cdr``, ``ros1``, ``json``, or another (undecodable) encoding.
        registry: the message definitions (None for JSON or when the log has none).
        convert: whether the data are REP-103 (see :func:`~wrenchid.logs.ros_messages.converts`).
    """

    def __init__(self, owner: RosAssembler, topic: str, msgtype: str, encoding: str,
                 registry: MsgRegistry | None, note: str | None) -> None:
        self.owner = owner
        self.topic = topic
        self.msgtype = msgtype
        self.encoding = encoding
        self.registry = registry
        self.note = note
        self.convert = converts(msgtype, owner.options.frame)
        self.uses: list[_Use] = []
        self.selectors: list[Selector] = []
        self.stamp_kind: StampKind | None = None
        self.stamp_index: tuple[int, ...] = ()
        self._decoders: dict[bool, BulkDecoder] = {}
        self._expect = 0
        self._prepared = False
        self._stores: list[ColumnStore | None] = []  # per selector, when stored on its own
        self._blocks: list[tuple[ColumnStore, list[tuple[int, int, int]], int]] = []
        self._owned: list[bool] = []  # per use: its columns are its own (may be modified)
        self._stamps = ColumnStore(0)
        self._log = ColumnStore(0)  # log times of the decoded messages
        self._failed_log: list[IntArray] = []  # ... of the messages that could not be
        self._passive_log = ColumnStore(0)  # ... of every message, for topics not decoded
        self._log_times: IntArray | None = None
        self._passive_times: IntArray | None = None
        self._columns: list[NDArray[Any]] | None = None
        self.count = 0
        self.failed = 0
        self.first_error: str | None = None
        self._json_ready = False
        self._pending: list[tuple[StreamRule, TopicSpec | None, str]] = []

    # -- planning ------------------------------------------------------------------------------

    @property
    def active(self) -> bool:
        """Whether messages of this topic need decoding."""
        return bool(self.uses) or bool(self._pending)

    def _selector(self, sel: Selector) -> int:
        if sel not in self.selectors:
            self.selectors.append(sel)
        return self.selectors.index(sel)

    def _add_use(self, rule: StreamRule, spec: TopicSpec | None) -> None:
        idx = tuple(self._selector(s) for s in rule.fields)
        self.uses.append(_Use(rule, idx, spec))

    def _plan_stamp(self, sample: Any = None) -> None:
        st = stamp_fields(self.msgtype, self.registry, sample)
        if st is not None:
            sels, kind = st
            self.stamp_kind = kind
            self.stamp_index = tuple(self._selector(s) for s in sels)

    def _plan(self, rules: Sequence[StreamRule],
              overrides: Sequence[tuple[str, TopicSpec]]) -> None:
        where = f"{self.owner.path}: topic override"
        for rule in rules:
            if self.registry is not None and not all(self._exists(s) for s in rule.fields):
                continue
            if self.registry is None and self.encoding != "json":
                continue
            if self.encoding == "json":
                self._pending.append((rule, None, ""))
            else:
                self._add_use(rule, None)
        for stream, spec in overrides:
            canonical = stream in CANONICAL_STREAMS
            label = f"{where} {stream}={spec.text}"
            if self.encoding not in ("cdr", "ros1", "json"):
                raise LogError(f"{label}: messages of {self.topic} are {self.encoding}-encoded, "
                               "which wrenchid does not decode")
            if self.encoding != "json" and self.registry is None:
                raise LogError(f"{label}: the log has no message definition for {self.msgtype}"
                               + (f" ({self.note})" if self.note else ""))
            if not spec.field:
                if not canonical:
                    rule = field_rule(stream, (), self._resolve((), label), False)
                else:
                    own = [r for r in rules_for(self.msgtype, self.topic) if r.stream == stream]
                    own = [r for r in own if self.registry is None
                           or all(self._exists(s) for s in r.fields)]
                    if not own:
                        fields = (self.registry.describe(self.registry.root)
                                  if self.registry is not None else "see the message")
                        raise LogError(
                            f"{label}: a {self.msgtype} message does not give the {stream} "
                            f"stream by itself; name a field with {stream}={self.topic}:FIELD "
                            f"(fields: {fields})")
                    for r in sorted(own, key=lambda r: -r.priority):
                        self._queue_override(_override(r), spec, label)
                    continue
            else:
                lists = [k for k, p in enumerate(spec.field) if isinstance(p, tuple)]
                if len(lists) > 1:
                    raise LogError(f"{label}: expected at most one index listing several "
                                   "elements ([0,1,...]) in a field path")
                if lists:
                    k = lists[0]
                    listed = spec.field[k]
                    assert isinstance(listed, tuple)
                    sels = [tuple(p for p in (*spec.field[:k], i, *spec.field[k + 1:])
                                  if not isinstance(p, tuple)) for i in listed]
                    rule = elements_rule(stream, sels, [self._resolve(s, label) for s in sels],
                                         canonical)
                else:
                    path = tuple(p for p in spec.field if not isinstance(p, tuple))
                    rule = field_rule(stream, path, self._resolve(path, label), canonical)
            self._queue_override(rule, spec, label)

    def _queue_override(self, rule: StreamRule, spec: TopicSpec, label: str) -> None:
        if self.encoding == "json":
            self._pending.append((rule, spec, label))
        else:
            self._add_use(rule, spec)

    def _exists(self, sel: Selector) -> bool:
        assert self.registry is not None
        try:
            resolve_selector(self.registry, sel)
        except LogError:
            return False
        return True

    def _resolve(self, sel: Selector, label: str) -> Resolved | None:
        if self.registry is None:
            return None
        return resolve_selector(self.registry, sel, where=label)

    # -- feeding -------------------------------------------------------------------------------

    def expect(self, n: int) -> None:
        """Announce the number of messages of the topic (sizes the column arrays)."""
        self._expect = n
        for st in (self._stamps, self._log, self._passive_log):
            st.expect = n

    def add_log_times(self, log_ns: NDArray[Any]) -> None:
        """Log times (ns) of messages of a topic that is not decoded (for the topic table);
        decoded topics take them from :meth:`add_cdr` and its siblings."""
        if len(log_ns) and not self.active:
            self._passive_log.add(np.asarray(log_ns, dtype=np.int64))

    def _prepare(self) -> None:
        """Decide how the decoded columns are kept, once the uses are all known.

        A use whose selectors no other use (nor the stamp) reads owns its columns; a use that
        owns several fixed-width columns keeps them side by side in one float64 block, so its
        stream is built in place (e.g. an IMU's acceleration and rate become the ``imu`` array
        without a copy).
        """
        self._prepared = True
        users = [0] * len(self.selectors)
        for use in self.uses:
            for i in set(use.sel_index):
                users[i] += 1
        stamp = set(self.stamp_index)
        self._owned = [all(users[i] == 1 and i not in stamp for i in use.sel_index)
                       and len(set(use.sel_index)) == len(use.sel_index) for use in self.uses]
        in_block: set[int] = set()
        for use, owned in zip(self.uses, self._owned, strict=True):
            if not owned or len(use.sel_index) < 2 or self.registry is None:
                continue
            widths = [fixed_width(self.registry, self.selectors[i]) for i in use.sel_index]
            if any(w is None for w in widths):
                continue
            parts, a = [], 0
            for i, w in zip(use.sel_index, widths, strict=True):
                assert w is not None
                parts.append((i, a, w))
                a += w
            self._blocks.append((ColumnStore(self._expect), parts, a))
            in_block.update(use.sel_index)
        self._stores = [ColumnStore(self._expect) if users[i] and i not in in_block else None
                        for i in range(len(self.selectors))]

    def _keep(self, columns: Sequence[NDArray[Any]], log_ns: IntArray) -> None:
        """Store one decoded batch."""
        if not self._prepared:
            self._prepare()
        self._log.add(log_ns)
        if self.stamp_kind is not None:
            self._stamps.add(stamps_from_columns([columns[i] for i in self.stamp_index],
                                                 self.stamp_kind))
        for st, col in zip(self._stores, columns, strict=True):
            if st is not None:
                st.add(col)
        for st, parts, width in self._blocks:
            st.add_block([(columns[i], a, w) for i, a, w in parts], width)
        self.count += int(log_ns.shape[0])

    def _decoder(self, big_endian: bool, wire: Wire) -> BulkDecoder:
        dec = self._decoders.get(big_endian)
        if dec is None:
            assert self.registry is not None
            dec = BulkDecoder(self.registry, wire, self.selectors, big_endian=big_endian)
            self._decoders[big_endian] = dec
        return dec

    def add_cdr(self, buf: Any, starts: NDArray[Any], sizes: NDArray[Any],
                log_ns: NDArray[Any]) -> None:
        """Decode CDR messages ``buf[starts[i]:starts[i] + sizes[i]]`` (with their 4-byte
        encapsulation header) logged at ``log_ns``."""
        if not self.uses or not len(starts):
            return
        starts = np.asarray(starts, dtype=np.int64)
        sizes = np.asarray(sizes, dtype=np.int64)
        log_ns = np.asarray(log_ns, dtype=np.int64)
        if int(sizes.min()) < 4:
            short = sizes < 4
            self._fail(log_ns[short], "message shorter than the CDR header")
            keep = ~short
            starts, sizes, log_ns = starts[keep], sizes[keep], log_ns[keep]
            if not starts.size:
                return
        kind = np.frombuffer(buf, dtype=np.uint8)[starts + 1]
        if int(kind.min()) == 1 and int(kind.max()) == 1:  # all little-endian CDR
            self._decode(self._decoder(False, "cdr"), buf, starts + 4, sizes - 4, log_ns)
            return
        little = kind == 1
        big = kind == 0
        other = ~(little | big)
        if other.any():
            kinds = sorted({int(k) for k in np.asarray(kind)[other][:50]})
            self._fail(log_ns[other], f"unsupported CDR encapsulation kind {kinds}")
        for is_big, mask in ((False, little), (True, big)):
            if mask.any():
                sel = mask if not mask.all() else slice(None)
                self._decode(self._decoder(is_big, "cdr"), buf, starts[sel] + 4, sizes[sel] - 4,
                             log_ns[sel])

    def add_ros1(self, buf: Any, starts: NDArray[Any], sizes: NDArray[Any],
                 log_ns: NDArray[Any]) -> None:
        """Decode ROS 1 messages ``buf[starts[i]:starts[i] + sizes[i]]`` logged at ``log_ns``."""
        if not self.uses or not len(starts):
            return
        self._decode(self._decoder(False, "ros1"), buf, np.asarray(starts, dtype=np.int64),
                     np.asarray(sizes, dtype=np.int64), np.asarray(log_ns, dtype=np.int64))

    def add_messages(self, buf: Any, starts: NDArray[Any], sizes: NDArray[Any],
                     log_ns: NDArray[Any]) -> None:
        """Messages ``buf[starts[i]:starts[i] + sizes[i]]`` of the topic's encoding logged at
        ``log_ns`` (the :class:`~wrenchid.logs.wire.sink.MessageSink` the wire readers feed):
        decoded by :meth:`add_cdr`, :meth:`add_ros1` or :meth:`add_json`."""
        if self.encoding == "cdr":
            self.add_cdr(buf, starts, sizes, log_ns)
        elif self.encoding == "ros1":
            self.add_ros1(buf, starts, sizes, log_ns)
        elif self.encoding == "json":
            self.add_json([bytes(buf[s:s + z]) for s, z in zip(starts.tolist(), sizes.tolist(),
                                                                 strict=True)], log_ns)

    def _decode(self, dec: BulkDecoder, buf: Any, starts: IntArray, sizes: IntArray,
                log_ns: IntArray) -> None:
        batch = dec.decode(buf, starts, sizes)
        full = batch.rows.size == starts.size
        if not full:
            lost = np.ones(starts.size, dtype=bool)
            lost[batch.rows] = False
            self._fail(log_ns[lost], batch.error or "corrupt message")
        if batch.rows.size:
            self._keep(batch.columns, log_ns if full else log_ns[batch.rows])

    def add_json(self, datas: Sequence[bytes], log_ns: NDArray[Any]) -> None:
        """Decode JSON messages logged at ``log_ns``."""
        if not self.active or not datas:
            return
        msgs: list[Any] = []
        times: list[int] = []
        for d, t in zip(datas, np.asarray(log_ns).tolist(), strict=True):
            try:
                msgs.append(json.loads(d))
                times.append(int(t))
            except (ValueError, UnicodeDecodeError) as err:
                self._fail(np.asarray([t], dtype=np.int64), f"invalid JSON ({err})")
        if not msgs:
            return
        if not self._json_ready:
            self._ready_json(msgs[0])
        cols = []
        for sel in self.selectors:
            rows = []
            for m in msgs:
                try:
                    rows.append(extract(m, sel))
                except (KeyError, IndexError, TypeError):
                    rows.append([])
            w = max((len(r) for r in rows), default=0)
            arr = np.full((len(rows), w), np.nan)
            for j, r in enumerate(rows):
                arr[j, :len(r)] = r
            cols.append(arr)
        self._keep(cols, np.asarray(times, dtype=np.int64))

    def _ready_json(self, sample: Any) -> None:
        self._json_ready = True
        for rule, spec, label in self._pending:
            ok = True
            for s in rule.fields:
                try:
                    vals = extract(sample, s)
                except (KeyError, IndexError, TypeError):
                    ok = False
                    vals = []
                if spec is not None and (not ok or not vals):
                    keys = ", ".join(sample) if isinstance(sample, dict) else type(sample).__name__
                    raise LogError(f"{label}: field path {spec.field_text or ''} is not a numeric "
                                   f"field of the JSON messages of {self.topic} (keys: {keys})")
            if ok:
                self._add_use(rule, spec)
        self._pending = []
        self._plan_stamp(sample)

    def _fail(self, log_ns: IntArray, why: str) -> None:
        self.failed += int(log_ns.shape[0])
        self._failed_log.append(np.asarray(log_ns, dtype=np.int64))
        self.first_error = self.first_error or why

    # -- results -------------------------------------------------------------------------------

    def log_times(self) -> IntArray:
        """Log times of every message of the topic (ns): decoded, failed, or not decoded."""
        if self._passive_times is None:
            self._passive_times = self._passive_log.result(np.empty(0, dtype=np.int64))
        parts = [p for p in (self.decoded_log_times(), *self._failed_log, self._passive_times)
                 if p.size]
        if not parts:
            return np.empty(0, dtype=np.int64)
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def columns(self) -> list[NDArray[Any]]:
        """The decoded columns, one ``(n, k)`` array (or view into a block) per selector."""
        if self._columns is None:
            empty = np.empty((0, 0))
            cols = [st.result(empty) if st is not None else empty for st in self._stores]
            cols += [empty] * (len(self.selectors) - len(cols))
            for st, parts, _ in self._blocks:
                block = st.result(empty)
                for i, a, w in parts:
                    cols[i] = block[:, a:a + w] if block.size else empty
            self._columns = cols
            self._stores = []
            self._blocks = []
        return self._columns

    def use_columns(self, k: int) -> list[NDArray[Any]]:
        """The columns of use ``k``: writable when the use owns them, read-only views else."""
        cols = self.columns()
        out = [cols[i] for i in self.uses[k].sel_index]
        if k < len(self._owned) and self._owned[k]:
            return out
        views = []
        for c in out:
            v = c.view()
            v.flags.writeable = False
            views.append(v)
        return views

    def stamps(self) -> IntArray | None:
        """The messages' own stamps (ns), or None when the type has none."""
        if self.stamp_kind is None:
            return None
        return self._stamps.result(np.empty(0, dtype=np.int64))

    def decoded_log_times(self) -> IntArray:
        """Log times of the decoded messages (ns)."""
        if self._log_times is None:
            self._log_times = self._log.result(np.empty(0, dtype=np.int64))
        return self._log_times

    def drop(self, index: int) -> None:
        """Drop one decoded column that no stream needs any more."""
        if self._columns is not None and index < len(self._columns):
            self._columns[index] = np.empty((0, 0))

    def release(self) -> None:
        """Drop the decoded columns and stamps (after the streams are built)."""
        self._columns = []
        self._stamps = ColumnStore(0)


def _override(rule: StreamRule) -> StreamRule:
    return StreamRule(rule.stream, 1000, rule.fields, rule.build, rule.usable, rule.unit,
                      rule.spatial, rule.columns)


def _index_hint(spec: TopicSpec) -> str:
    """A hint for an override whose field path has an index: past the end it reads nothing."""
    if not any(isinstance(p, int | tuple) for p in spec.field):
        return ""
    return " (an index past the end of a sequence reads nothing: check it against the length)"


def _topic_match(name: str, wanted: str) -> bool:
    return name == wanted or name.lstrip("/") == wanted.lstrip("/")


class RosAssembler:
    """Collects the topics of one ROS log and builds its Recording.

    Args:
        path: the log (for messages).
        fmt: the Recording's format name (``mcap``, ``bag1``, ``bag2``).
        options: the read options.
    """

    def __init__(self, path: Path, fmt: str, options: ReadOptions) -> None:
        self.path = path
        self.fmt = fmt
        self.options = options
        self.plans: dict[tuple[str, str], TopicPlan] = {}
        self.issues: list[Issue] = []
        self.metadata: dict[str, Any] = {}

    def add_topic(self, topic: str, msgtype: str, encoding: str,
                  registry: MsgRegistry | None, note: str | None = None) -> TopicPlan:
        """Plan a topic (again: returns the existing plan).

        Args:
            topic: topic name.
            msgtype: message type name, as the log gives it.
            encoding: ``cdr``, ``ros1``, ``json`` or the log's encoding name.
            registry: parsed message definitions, or None (JSON, or none in the log).
            note: why there is no registry, when there is none.

        Raises:
            LogError: an override names a field this type does not have.
        """
        key = (topic, msgtype)
        plan = self.plans.get(key)
        if plan is not None:
            return plan
        plan = TopicPlan(self, topic, msgtype, encoding, registry, note)
        self.plans[key] = plan
        opts = self.options
        overrides = [(s, spec) for s, spec in opts.topics.items()
                     if _topic_match(topic, spec.topic)]
        forced = {s for s, _ in overrides}
        rules = [r for r in rules_for(msgtype, topic)
                 if r.stream not in forced and (opts.streams is None or r.stream in opts.streams)]
        if encoding not in ("cdr", "ros1", "json"):
            if overrides:
                plan._plan([], overrides)  # raises
            return plan
        plan._plan(rules, overrides)
        if plan.active and encoding != "json":
            plan._plan_stamp()
        if registry is None and encoding != "json" and note:
            self.issue("unsupported", topic, f"{topic}: {note}; not decoded")
        return plan

    def issue(self, kind: str, where: str, message: str) -> None:
        """Record an Issue."""
        self.issues.append(Issue(kind, where, message))

    def check_overrides(self) -> None:
        """Raise when an override names a topic the log does not have."""
        names = sorted({t for t, _ in self.plans})
        if self.options.topics and not names:
            raise LogError(f"{self.path}: the log holds no topics (no channels were recorded), "
                           "so there is nothing to read")
        for stream, spec in self.options.topics.items():
            if not any(_topic_match(t, spec.topic) for t in names):
                present = ", ".join(names[:20]) or "none"
                more = f" and {len(names) - 20} more" if len(names) > 20 else ""
                raise LogError(f"{self.path}: topic override {stream}={spec.text}: no topic "
                               f"{spec.topic} in the log; topics present: {present}{more}")

    # -- building ------------------------------------------------------------------------------

    def finish(self) -> Recording:
        """Resolve, convert and build the Recording."""
        self.check_overrides()
        plans = sorted(self.plans.values(), key=lambda p: p.topic)
        self._note_failures(plans)
        chosen, ambiguous = self._choose(plans)
        streams = self._build_streams(plans, chosen)
        topics = self._topic_table(plans, chosen, ambiguous)
        firsts = [t.first_ns for t in topics if t.first_ns is not None]
        lasts = [t.last_ns for t in topics if t.last_ns is not None]
        firsts += [int(s.t_ns[0]) for s in streams.values() if len(s)]
        lasts += [int(s.t_ns[-1]) for s in streams.values() if len(s)]
        start = min(firsts) if firsts else 0
        end = max(lasts) if lasts else start
        ordered = {k: streams[k] for k in sorted(streams, key=_order)}
        return Recording(path=self.path, format=self.fmt, start_ns=start, end_ns=end,
                         topics=tuple(topics), streams=ordered, issues=tuple(self.issues),
                         ambiguous=ambiguous, metadata=dict(self.metadata))

    def _note_failures(self, plans: Sequence[TopicPlan]) -> None:
        """An Issue (strict mode: an error) per topic with messages that could not be decoded."""
        for plan in plans:
            if plan.failed:
                msg = (f"{plan.topic}: {plan.failed} messages could not be decoded "
                       f"({plan.first_error}); skipped")
                if self.options.strict:
                    raise LogError(f"{self.path}: {msg} (strict mode)")
                self.issues.append(Issue("corrupt", plan.topic, msg))

    def _choose(self, plans: Sequence[TopicPlan]
                ) -> tuple[dict[str, tuple[TopicPlan, _Use]], dict[str, tuple[str, ...]]]:
        """The topic and use giving each stream (overrides first, then the highest priority;
        ties are ambiguous, and reported), and the ambiguous streams with their topics.

        Raises:
            LogError: an override whose topic gives no usable values.
        """
        forced: dict[str, tuple[TopicPlan, _Use]] = {}
        cands: dict[str, list[tuple[int, TopicPlan, _Use]]] = {}
        for plan in plans:
            for k, use in enumerate(plan.uses):
                sub = plan.use_columns(k)
                if use.spec is not None:
                    if use.rule.stream not in forced and use.rule.usable(sub):
                        forced[use.rule.stream] = (plan, use)
                    continue
                if plan.count and use.rule.usable(sub):
                    cands.setdefault(use.rule.stream, []).append((use.rule.priority, plan, use))
        for stream, spec in self.options.topics.items():
            if stream not in forced:
                plan_m = next((p for p in plans if _topic_match(p.topic, spec.topic)), None)
                n = plan_m.count if plan_m is not None else 0
                why = "has no messages" if n == 0 else "holds no usable values for it"
                raise LogError(f"{self.path}: topic override {stream}={spec.text}: {spec.topic} "
                               f"{why}" + (_index_hint(spec) if n else ""))
        chosen: dict[str, tuple[TopicPlan, _Use]] = dict(forced)
        ambiguous: dict[str, tuple[str, ...]] = {}
        for stream, lst in cands.items():
            if stream in chosen:
                continue
            best = max(p for p, _, _ in lst)
            top = [(pl, u) for p, pl, u in lst if p == best]
            tied = sorted({pl.topic for pl, _ in top})
            if len(tied) == 1:
                chosen[stream] = top[0]
            else:
                ambiguous[stream] = tuple(tied)
                self.issues.append(Issue("ambiguous", stream,
                                         f"stream {stream}: several topics could give it "
                                         f"({', '.join(tied)}); choose with --topic "
                                         f"{stream}=TOPIC"))
        return chosen, ambiguous

    def _build_streams(self, plans: Sequence[TopicPlan],
                       chosen: Mapping[str, tuple[TopicPlan, _Use]]) -> dict[str, Series]:
        """Stamps, values and Series of the chosen streams, one topic at a time, releasing
        each topic's columns once its streams are built."""
        streams: dict[str, Series] = {}
        by_plan: dict[int, list[tuple[str, _Use]]] = {}
        for stream, (plan, use) in chosen.items():
            by_plan.setdefault(id(plan), []).append((stream, use))
        for plan in plans:
            if id(plan) not in by_plan:
                plan.release()
        for plan in plans:
            todo = by_plan.get(id(plan))
            if not todo:
                plan.release()
                continue
            choice = choose_stamps(plan.topic, plan.stamps(), plan.decoded_log_times(),
                                   plan.stamp_kind)
            if choice.issue is not None:
                self.issues.append(choice.issue)
            todo = sorted(todo, key=lambda x: _order(x[0]))
            for j, (stream, use) in enumerate(todo):
                k = next(n for n, u in enumerate(plan.uses) if u is use)
                series = self._series(plan, stream, use, plan.use_columns(k), choice.t_ns,
                                      choice.source)
                if series is not None:
                    streams[stream] = series
                later = {i for _, u in todo[j + 1:] for i in u.sel_index}
                for i in use.sel_index:
                    if i not in later:
                        plan.drop(i)
            del choice
            plan.release()
        return streams

    def _series(self, plan: TopicPlan, stream: str, use: _Use, cols: list[NDArray[Any]],
                t_ns: IntArray, stamp: str) -> Series | None:
        rule = use.rule
        values = rule.build(cols, plan.convert)
        del cols
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 1:
            values = values[:, None]
        label = (f"topic override {stream}={use.spec.text}" if use.spec is not None
                 else f"stream {stream} ({plan.topic})")
        want = expected_width(stream)
        if want is not None and values.shape[1] != want:
            msg = (f"{self.path}: {label}: expected {want} numbers per message, "
                   f"got {values.shape[1]}")
            if use.spec is not None:
                raise LogError(msg)
            self.issue("other", plan.topic, msg)
            return None
        if values.shape[0] and not _any_finite_row(values):
            msg = f"{label}: no finite samples in {values.shape[0]} messages"
            if use.spec is not None:
                raise LogError(f"{self.path}: {msg}{_index_hint(use.spec)}")
            self.issue("nonfinite", plan.topic, f"{msg}; stream not read")
            return None
        spatial = rule.spatial
        frame = ("ros" if plan.convert else "ned") if spatial else "none"
        source = Source(topic=plan.topic, msgtype=plan.msgtype,
                        field=use.spec.field_text if use.spec is not None else None,
                        frame=frame, stamp="header" if stamp == "header" else "log",  # type: ignore[arg-type]
                        unit=rule.unit)
        return finalize_series(stream, t_ns, values, source, self.options, self.issues,
                               path=self.path, columns=rule.columns)

    def _topic_table(self, plans: Sequence[TopicPlan],
                     chosen: Mapping[str, tuple[TopicPlan, _Use]],
                     ambiguous: Mapping[str, tuple[str, ...]]) -> list[TopicInfo]:
        nominal: dict[str, str] = {}
        nominal_amb: dict[str, tuple[str, ...]] = {}
        if self.options.streams is not None and not self.options.streams:
            nominal, nominal_amb = _nominal(plans)
        out = []
        for plan in plans:
            t = plan.log_times()
            d = np.diff(t)
            if bool((d < 0).any()):
                t = np.sort(t)
                d = np.diff(t)
            rate, gaps = _rate_and_gaps(d)
            del d
            mine = [s for s, (p, _) in chosen.items() if p is plan]
            mine += [s for s, tp in nominal.items() if tp == plan.topic and s not in mine]
            amb = [s for s, tops in {**nominal_amb, **ambiguous}.items() if plan.topic in tops]
            out.append(TopicInfo(
                topic=plan.topic, msgtype=plan.msgtype, count=int(t.size),
                first_ns=int(t[0]) if t.size else None,
                last_ns=int(t[-1]) if t.size else None,
                rate_hz=rate,
                gaps=gaps,
                stream=",".join(sorted(mine, key=_order)) or None,
                candidates=tuple(sorted(amb, key=_order)),
            ))
        return out


def _nominal(plans: Sequence[TopicPlan]) -> tuple[dict[str, str], dict[str, tuple[str, ...]]]:
    """Stream mapping by message type alone (for the topic table without decoding)."""
    cands: dict[str, list[tuple[int, str]]] = {}
    for plan in plans:
        if not plan.log_times().size:
            continue
        for rule in rules_for(plan.msgtype, plan.topic):
            cands.setdefault(rule.stream, []).append((rule.priority, plan.topic))
    chosen: dict[str, str] = {}
    amb: dict[str, tuple[str, ...]] = {}
    for stream, lst in cands.items():
        best = max(p for p, _ in lst)
        top = sorted({t for p, t in lst if p == best})
        if len(top) == 1:
            chosen[stream] = top[0]
        else:
            amb[stream] = tuple(top)
    return chosen, amb


def _rate_and_gaps(d: NDArray[np.int64]) -> tuple[float, int]:
    """Median rate (Hz) and gap count from the intervals of sorted stamps: the values of
    :func:`~wrenchid.recording.median_rate` and :func:`~wrenchid.recording.count_gaps`, from one
    difference and one median instead of two of each."""
    pos = d[d > 0]
    if pos.size == 0:
        return 0.0, 0
    med = np.median(pos)
    gaps = int(np.count_nonzero(d > 5.0 * med)) if d.size >= 2 else 0
    return float(1e9 / med), gaps


def _any_finite_row(values: NDArray[np.float64]) -> bool:
    step = max(1, values.shape[0] // 4096)
    return any(bool(np.isfinite(part).all(axis=1).any()) for part in (values[::step], values))


def _order(stream: str) -> tuple[int, str]:
    return (CANONICAL_STREAMS.index(stream) if stream in CANONICAL_STREAMS else 99, stream)
