adapt-status localhost
