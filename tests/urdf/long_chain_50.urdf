<?xml version="1.0"?>
<!-- a serial chain of 50 revolute joints -->
<robot name="long_chain_50">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="0 0 0.15"/><mass value="0.8"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0.1200"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link2"><inertial><origin xyz="0 0 0.15"/><mass value="0.5657"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.0975"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link3"><inertial><origin xyz="0 0 0.15"/><mass value="0.4619"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0 0 0.0863"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link4"><inertial><origin xyz="0 0 0.15"/><mass value="0.4"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint4" type="revolute"><parent link="link3"/><child link="link4"/><origin xyz="0 0 0.0792"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link5"><inertial><origin xyz="0 0 0.15"/><mass value="0.3578"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint5" type="revolute"><parent link="link4"/><child link="link5"/><origin xyz="0 0 0.0740"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link6"><inertial><origin xyz="0 0 0.15"/><mass value="0.3266"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint6" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0 0 0.0701"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link7"><inertial><origin xyz="0 0 0.15"/><mass value="0.3024"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint7" type="revolute"><parent link="link6"/><child link="link7"/><origin xyz="0 0 0.0669"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link8"><inertial><origin xyz="0 0 0.15"/><mass value="0.2828"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint8" type="revolute"><parent link="link7"/><child link="link8"/><origin xyz="0 0 0.0643"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link9"><inertial><origin xyz="0 0 0.15"/><mass value="0.2667"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint9" type="revolute"><parent link="link8"/><child link="link9"/><origin xyz="0 0 0.0621"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link10"><inertial><origin xyz="0 0 0.15"/><mass value="0.253"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint10" type="revolute"><parent link="link9"/><child link="link10"/><origin xyz="0 0 0.0601"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link11"><inertial><origin xyz="0 0 0.15"/><mass value="0.2412"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint11" type="revolute"><parent link="link10"/><child link="link11"/><origin xyz="0 0 0.0584"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link12"><inertial><origin xyz="0 0 0.15"/><mass value="0.2309"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint12" type="revolute"><parent link="link11"/><child link="link12"/><origin xyz="0 0 0.0569"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link13"><inertial><origin xyz="0 0 0.15"/><mass value="0.2219"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint13" type="revolute"><parent link="link12"/><child link="link13"/><origin xyz="0 0 0.0556"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link14"><inertial><origin xyz="0 0 0.15"/><mass value="0.2138"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint14" type="revolute"><parent link="link13"/><child link="link14"/><origin xyz="0 0 0.0544"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link15"><inertial><origin xyz="0 0 0.15"/><mass value="0.2066"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint15" type="revolute"><parent link="link14"/><child link="link15"/><origin xyz="0 0 0.0533"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link16"><inertial><origin xyz="0 0 0.15"/><mass value="0.2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint16" type="revolute"><parent link="link15"/><child link="link16"/><origin xyz="0 0 0.0522"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link17"><inertial><origin xyz="0 0 0.15"/><mass value="0.194"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint17" type="revolute"><parent link="link16"/><child link="link17"/><origin xyz="0 0 0.0513"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link18"><inertial><origin xyz="0 0 0.15"/><mass value="0.1886"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint18" type="revolute"><parent link="link17"/><child link="link18"/><origin xyz="0 0 0.0504"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link19"><inertial><origin xyz="0 0 0.15"/><mass value="0.1835"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint19" type="revolute"><parent link="link18"/><child link="link19"/><origin xyz="0 0 0.0496"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link20"><inertial><origin xyz="0 0 0.15"/><mass value="0.1789"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint20" type="revolute"><parent link="link19"/><child link="link20"/><origin xyz="0 0 0.0489"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link21"><inertial><origin xyz="0 0 0.15"/><mass value="0.1746"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint21" type="revolute"><parent link="link20"/><child link="link21"/><origin xyz="0 0 0.0481"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link22"><inertial><origin xyz="0 0 0.15"/><mass value="0.1706"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint22" type="revolute"><parent link="link21"/><child link="link22"/><origin xyz="0 0 0.0475"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link23"><inertial><origin xyz="0 0 0.15"/><mass value="0.1668"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint23" type="revolute"><parent link="link22"/><child link="link23"/><origin xyz="0 0 0.0468"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link24"><inertial><origin xyz="0 0 0.15"/><mass value="0.1633"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint24" type="revolute"><parent link="link23"/><child link="link24"/><origin xyz="0 0 0.0463"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link25"><inertial><origin xyz="0 0 0.15"/><mass value="0.16"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint25" type="revolute"><parent link="link24"/><child link="link25"/><origin xyz="0 0 0.0457"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link26"><inertial><origin xyz="0 0 0.15"/><mass value="0.1569"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint26" type="revolute"><parent link="link25"/><child link="link26"/><origin xyz="0 0 0.0452"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link27"><inertial><origin xyz="0 0 0.15"/><mass value="0.154"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint27" type="revolute"><parent link="link26"/><child link="link27"/><origin xyz="0 0 0.0446"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link28"><inertial><origin xyz="0 0 0.15"/><mass value="0.1512"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint28" type="revolute"><parent link="link27"/><child link="link28"/><origin xyz="0 0 0.0442"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link29"><inertial><origin xyz="0 0 0.15"/><mass value="0.1486"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint29" type="revolute"><parent link="link28"/><child link="link29"/><origin xyz="0 0 0.0437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link30"><inertial><origin xyz="0 0 0.15"/><mass value="0.1461"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint30" type="revolute"><parent link="link29"/><child link="link30"/><origin xyz="0 0 0.0433"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link31"><inertial><origin xyz="0 0 0.15"/><mass value="0.1437"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint31" type="revolute"><parent link="link30"/><child link="link31"/><origin xyz="0 0 0.0428"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link32"><inertial><origin xyz="0 0 0.15"/><mass value="0.1414"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint32" type="revolute"><parent link="link31"/><child link="link32"/><origin xyz="0 0 0.0424"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link33"><inertial><origin xyz="0 0 0.15"/><mass value="0.1393"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint33" type="revolute"><parent link="link32"/><child link="link33"/><origin xyz="0 0 0.0420"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link34"><inertial><origin xyz="0 0 0.15"/><mass value="0.1372"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint34" type="revolute"><parent link="link33"/><child link="link34"/><origin xyz="0 0 0.0417"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link35"><inertial><origin xyz="0 0 0.15"/><mass value="0.1352"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint35" type="revolute"><parent link="link34"/><child link="link35"/><origin xyz="0 0 0.0413"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link36"><inertial><origin xyz="0 0 0.15"/><mass value="0.1333"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint36" type="revolute"><parent link="link35"/><child link="link36"/><origin xyz="0 0 0.0410"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link37"><inertial><origin xyz="0 0 0.15"/><mass value="0.1315"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint37" type="revolute"><parent link="link36"/><child link="link37"/><origin xyz="0 0 0.0406"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link38"><inertial><origin xyz="0 0 0.15"/><mass value="0.1298"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint38" type="revolute"><parent link="link37"/><child link="link38"/><origin xyz="0 0 0.0403"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link39"><inertial><origin xyz="0 0 0.15"/><mass value="0.1281"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint39" type="revolute"><parent link="link38"/><child link="link39"/><origin xyz="0 0 0.0400"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link40"><inertial><origin xyz="0 0 0.15"/><mass value="0.1265"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint40" type="revolute"><parent link="link39"/><child link="link40"/><origin xyz="0 0 0.0397"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link41"><inertial><origin xyz="0 0 0.15"/><mass value="0.1249"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint41" type="revolute"><parent link="link40"/><child link="link41"/><origin xyz="0 0 0.0394"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link42"><inertial><origin xyz="0 0 0.15"/><mass value="0.1234"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint42" type="revolute"><parent link="link41"/><child link="link42"/><origin xyz="0 0 0.0391"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link43"><inertial><origin xyz="0 0 0.15"/><mass value="0.122"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint43" type="revolute"><parent link="link42"/><child link="link43"/><origin xyz="0 0 0.0388"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link44"><inertial><origin xyz="0 0 0.15"/><mass value="0.1206"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint44" type="revolute"><parent link="link43"/><child link="link44"/><origin xyz="0 0 0.0386"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link45"><inertial><origin xyz="0 0 0.15"/><mass value="0.1193"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint45" type="revolute"><parent link="link44"/><child link="link45"/><origin xyz="0 0 0.0383"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link46"><inertial><origin xyz="0 0 0.15"/><mass value="0.118"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint46" type="revolute"><parent link="link45"/><child link="link46"/><origin xyz="0 0 0.0380"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link47"><inertial><origin xyz="0 0 0.15"/><mass value="0.1167"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint47" type="revolute"><parent link="link46"/><child link="link47"/><origin xyz="0 0 0.0378"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link48"><inertial><origin xyz="0 0 0.15"/><mass value="0.1155"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint48" type="revolute"><parent link="link47"/><child link="link48"/><origin xyz="0 0 0.0376"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link49"><inertial><origin xyz="0 0 0.15"/><mass value="0.1143"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint49" type="revolute"><parent link="link48"/><child link="link49"/><origin xyz="0 0 0.0373"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link50"><inertial><origin xyz="0 0 0.15"/><mass value="0.1131"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint50" type="revolute"><parent link="link49"/><child link="link50"/><origin xyz="0 0 0.0371"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
</robot>
