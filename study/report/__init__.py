"""The report layer: every Markdown table, figure and HTML page of the study is made here."""
