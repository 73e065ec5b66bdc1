"""The JSON report, report diffs, the HTML review page and PNG drawings."""
