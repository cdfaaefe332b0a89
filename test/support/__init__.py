"""Helpers the tests share, imported as ``from support.x import ...`` (pytest.ini puts test/ on
the path): configs' paths (``paths``), the diverging test game (``diverging_game``), graph
processes and probes (``graph_nodes``), network namespaces as hosts (``netns``), a recording made
in-process (``recording_helpers``) and a stand-in robot node (``standin_robot``).
Not tests themselves: nothing here is named test_*."""
