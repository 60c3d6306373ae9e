# splitray_protocol: the flatbuffers schema, message codecs and the shared-memory and
# ZeroMQ transports. Built with the two-process work; nothing here yet.
