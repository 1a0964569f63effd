"""Golden-render comparisons and the pytest plugin's fixture behind ``extrutool_pytest``."""
