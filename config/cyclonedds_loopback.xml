<?xml version="1.0" encoding="UTF-8"?>
<!-- cyclonedds on this machine only: 127.0.0.1, no multicast, 64 kB datagrams.
     export CYCLONEDDS_URI=file://$PWD/config/cyclonedds_loopback.xml  (also what `--loopback` uses) -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <Peers><Peer Address="127.0.0.1"/></Peers>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>50</MaxAutoParticipantIndex>
    </Discovery>
  </Domain>
</CycloneDDS>
