# An event the operator should hear about, forwarded by the gateway as an RCP notification.

builtin_interfaces/Time stamp
string kind       # e.g. object_detected, object_lost, control, link, progress, fault
string subject    # what the event is about, e.g. an object id or an action name
string text       # human-readable description
