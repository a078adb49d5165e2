"""What reads run directories back: ``report`` (one table of runs and a page of plots,
`mptjax report`) and ``server`` (`mptjax view`: a local page that plays a video with its
tracking results; click a person to follow them, then export their trajectory or a video
highlighting them; ``page.html`` is its page)."""
