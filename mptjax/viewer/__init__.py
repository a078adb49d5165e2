"""`mptjax view`: a local page that plays a video with its tracking results; click a person to
follow them, then export their trajectory (CSV, JSON) or a video highlighting them."""
