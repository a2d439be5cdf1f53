"""Every benchmark behind ``suf bench``, one module each; each writes a Markdown table and its JSON."""
