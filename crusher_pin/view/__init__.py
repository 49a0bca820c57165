"""Meshcat: the viewer (``viewer``: scene, animation, HTML export) and its server and
recorder (``meshcat_backend``). Imported only when used (``crusher_pin.CrusherViewer``)."""
