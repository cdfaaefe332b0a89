"""A node's guard over its input streams (graph.message_checks): refusals counted, sources watched."""
from __future__ import annotations

import time

from .messages import sequence_number


class InputGuard:
    """A node's side of graph.message_checks: counts a refused message by reason, warns about
    it (once per reason per few seconds, naming the stream and the message's claimed sender),
    and fills the rejected_* / source_conflicts fields of the node's status messages.

    It also watches who publishes the node's input streams (discovery, once a second): the
    first publisher of a stream found among the nodes allowed to publish it is its source;
    any other is a conflict, reported by node name and GID. When the source leaves the
    graph, the next publisher found takes over (a restarted plant or bridge). rclpy of Jazzy gives no publisher GID with a message (MessageInfo has
    only timestamps and sequence numbers), so a conflicting publisher's messages are refused
    by their content (the checks), not by their sender.
    """

    def __init__(self, node, warn_period: float = 5.0):
        from .message_checks import Rejections

        self.node = node
        self.rejections = Rejections(warn_period)
        self.sources: dict = {}  # resolved topic -> (node, gid) locked onto
        self.allowed: dict = {}  # resolved topic -> set of node names that may publish it
        self.conflicts: list = []  # "topic: /ns/node (gid)"
        self.single: set = set()  # topics with one source, locked by GID
        self._watch: list = []
        from .message_checks import SequenceLock

        # The writer of each single-source stream, by its messages' sequence numbers: the lock
        # moves to a new writer only when the locked source has left the graph.
        self.sequences = SequenceLock()
        self._relative: dict = {}

    def reject(self, reason: str, stream: str, detail: str = "") -> None:
        now = time.monotonic()
        if self.rejections.reject(reason, now):
            count = self.rejections.counts[reason]
            self.node.get_logger().warning(
                f"refused a message on {stream} ({reason}{': ' + detail if detail else ''}); "
                f"{count} refused for this reason so far")

    def from_source(self, topic: str, info, stream=None) -> bool:
        """Whether a message of ``topic`` (with its message ``info``) continues the publication
        sequence of the writer the stream is locked onto (``stream``, default the topic: one
        lock per player on a shared topic, say); refused ones are counted (NOT_THE_SOURCE).
        The node calls ``source_took`` once the message has passed its other checks."""
        from .message_checks import NOT_THE_SOURCE

        key = topic if stream is None else (topic, stream)
        if self.sequences.check(key, sequence_number(info)) is None:
            return True
        self.reject(NOT_THE_SOURCE, topic, f"publication {sequence_number(info)} is not the next of the locked writer")
        return False

    def source_took(self, topic: str, info, stream=None) -> None:
        """A message that from_source let through passed every other check: the lock moves on."""
        self.sequences.took(topic if stream is None else (topic, stream), sequence_number(info))

    def watch(self, topic: str, allowed_nodes=None, single: bool = False) -> None:
        """Report every publisher of ``topic`` from a node not in ``allowed_nodes`` (None: any
        node) and, if ``single``, every one but the first found (one source per stream)."""
        resolved = self.node.resolve_topic_name(topic)
        self._watch.append(resolved)
        self._relative[resolved] = topic  # from_source keys its locks by the name the node uses
        if allowed_nodes is not None:
            self.allowed[resolved] = set(allowed_nodes)
        if single:
            self.single.add(resolved)
        if len(self._watch) == 1:
            self.node.create_timer(1.0, self.check_sources)

    def check_sources(self) -> None:
        own = self.node.get_name()
        for topic in self._watch:
            try:
                infos = self.node.get_publishers_info_by_topic(topic)
            except Exception:  # noqa: BLE001 - a graph query during shutdown
                return
            gids = {"".join(f"{b:02x}" for b in info.endpoint_gid[:16]) for info in infos}
            if topic in self.sources and self.sources[topic] not in gids:
                del self.sources[topic]  # the source left the graph: the next one takes over
                self.sequences.unlock(self._relative[topic])
            for info in infos:
                if info.node_name == own and info.node_namespace == self.node.get_namespace():
                    continue
                gid = "".join(f"{b:02x}" for b in info.endpoint_gid[:16])
                who = f"{info.node_namespace.rstrip('/')}/{info.node_name} ({gid})"
                allowed = self.allowed.get(topic)
                if allowed is not None and info.node_name not in allowed:
                    ok = False
                elif topic in self.single:
                    self.sources.setdefault(topic, gid)
                    ok = self.sources[topic] == gid
                else:
                    ok = True
                entry = f"{topic}: {who}"
                if not ok and entry not in self.conflicts:
                    self.conflicts.append(entry)
                    self.node.get_logger().warning(f"a second publisher on {topic}: {who}; its messages are checked, "
                                                   "not believed")

    def fill(self, msg, conflicts: bool = True) -> None:
        msg.rejected_reasons, msg.rejected_counts = self.rejections.fields()
        if conflicts:
            msg.source_conflicts = list(self.conflicts)
